"""The propagation kernels against the bare FFTs they need and against peer libraries (LightPipes, diffractsim) when
installed: time, memory, and the peers' agreement with the matched kernels (definitions: ``propagation.md``).
``benchmarks/speed.py`` imports its field, distances, kernels and baselines, so importing it configures nothing.
"""

from __future__ import annotations

import importlib.metadata
import os
import time
import tracemalloc

import jax
import jax.numpy as jnp
import numpy as np

import wavemoire as wm
from wavemoire._fft import fast_length

from _bench import (  # benchmarks/ is on sys.path when run as a script
    Timing, error_text, fmt_mib, fmt_ratio, fmt_spread, fmt_time, helpers, median_times, pyplot, rel_l2, run_parts,
    sampling_notes, save_plot, time_jit,
)

DX = 4e-6  # input pitch (m)
WAVELENGTH = 532e-9  # (m)
Z_SAME_GRID = 5e-3  # asm / fresnel_transfer distance (m), also the peers'
AGREEMENT_N = 512  # grid of the one-off peer agreement check
ANOMALY_RATIO = 1.3  # kernel / FFTs above this is reported as an anomaly
PEER_LIMIT = 60.0  # a peer is skipped at a size whose predicted (or warm-up) time exceeds this (s)
SIZES, QUICK_SIZES = (1024, 2048, 4096), (256, 512)


def z_fresnel(n: int) -> float:
    """Distance (m) for the single-FFT / zoom Fresnel kernels: 10 % beyond the chirp-sampling limit N dx^2 / lambda."""
    return 1.1 * n * DX**2 / WAVELENGTH


def aperture(n: int) -> np.ndarray:
    """The test field: a circular aperture of diameter N dx / 3 (area-weighted edges), complex64, host array."""
    return np.asarray(wm.circular_aperture((n, n), DX, n * DX / 3), dtype=np.complex64)


def _same_grid(n: int) -> float:
    return Z_SAME_GRID


# name -> (function of (u, z), distance for size n, baseline name); dx and the wavelength are constants.
KERNELS = {
    "asm": (lambda u, z: wm.asm(u, DX, WAVELENGTH, z), _same_grid, "fft2+ifft2 (2N)^2"),
    "fresnel_transfer": (lambda u, z: wm.fresnel_transfer(u, DX, WAVELENGTH, z), _same_grid, "fft2+ifft2 (2N)^2"),
    "fresnel": (lambda u, z: wm.fresnel(u, DX, WAVELENGTH, z), z_fresnel, "fft2 N^2"),
    "fresnel_zoom": (lambda u, z: wm.fresnel_zoom(u, DX, WAVELENGTH, z, dx_out=DX), z_fresnel, "Bluestein 1D FFTs"),
    "asm[periodic]": (lambda u, z: wm.asm(u, DX, WAVELENGTH, z, periodic=True), _same_grid, "fft2+ifft2 N^2"),
    "fresnel_transfer[periodic]": (lambda u, z: wm.fresnel_transfer(u, DX, WAVELENGTH, z, periodic=True),
                                   _same_grid, "fft2+ifft2 N^2"),
}


def baseline_case(name: str, n: int):
    """(function, host arguments) of a bare-FFT baseline at size ``n``; the Bluestein inputs are random."""

    def padded_pair(a):  # the textbook linear convolution's transforms: zero-pad to (2N)^2 in fft2, crop back to N^2
        return jnp.fft.ifft2(jnp.fft.fft2(a, s=(2 * n, 2 * n)))[..., :n, :n]

    def bluestein(a, b):  # what the separable chirp-z needs: fft + ifft along the last axis of (N, L), then (M, L)
        return tuple(jnp.fft.ifft(jnp.fft.fft(x, axis=-1), axis=-1) for x in (a, b))

    if name == "Bluestein 1D FFTs":
        rng = np.random.default_rng(0)
        shape = (n, fast_length(2 * n - 1))  # M = N output rows: L >= N + M - 1
        a, b = ((rng.standard_normal(shape) + 1j * rng.standard_normal(shape)).astype(np.complex64) for _ in "ab")
        return bluestein, (a, b)
    fn = {"fft2+ifft2 (2N)^2": padded_pair, "fft2 N^2": jnp.fft.fft2,
          "fft2+ifft2 N^2": lambda a: jnp.fft.ifft2(jnp.fft.fft2(a))}[name]
    return fn, (aperture(n),)


def part_kernels(args, repeats, budget, report, data):
    report.section(
        "wavemoire kernels vs the bare FFTs they need",
        "`kernel/FFTs`: the kernel's time (jitted, the field and z traced, dx and the wavelength constants) over "
        "its FFTs' (jitted, inputs as arguments): for `asm` and `fresnel_transfer` the textbook padded convolution's "
        "transforms, `fft2(u, s=(2N, 2N))`, `ifft2` and the crop to N x N, from the same N x N field (the pair the "
        "kernels run, so the ratio is the cost of the transfer function, the checks and the multiply); `fresnel`: "
        "one `fft2` of N x N; `fresnel_zoom` (chirp-z): `fft` + `ifft` along the last axis of an (N, L) and an (M, "
        "L) array, M = N, L the smallest 2,3,5,7-smooth integer >= N + M - 1; `[periodic]` (unpadded, the match of "
        f"the peers): `fft2` + `ifft2` of N x N. Ratios above {ANOMALY_RATIO} are **bold**. Memory: XLA's buffer "
        "plan (temp + output + argument), MiB.",
    )
    table = report.table(["N", "kernel", "time (ms)", "spread", "x", "FFT baseline", "FFTs (ms)", "kernel/FFTs",
                          "kernel MiB", "FFTs MiB"], "rlrrrlrrrr")
    anomalies = []
    report.body(lambda: f"### Anomalies (kernel/FFTs > {ANOMALY_RATIO})\n\n" + ("\n".join(anomalies) or "None."))
    kernels, baselines = data.setdefault("kernels", {}), data.setdefault("baselines", {})  # (kernel, N) -> Timing
    for n in QUICK_SIZES if args.quick else SIZES:
        for name, (fn, zf, base) in KERNELS.items():
            bfn, bargs = baseline_case(base, n)
            with sampling_notes(report.note, f"`{name}` N={n}"):
                t, bt = time_jit([(fn, (jnp.asarray(aperture(n)), jnp.float32(zf(n)))),
                                  (bfn, tuple(jnp.asarray(a) for a in bargs))], repeats, budget)
            kernels[name, n], baselines[name, n] = t, bt
            r = fmt_ratio(t, bt)
            if float(r) > ANOMALY_RATIO:
                anomalies.append(f"- N={n} `{name}`: {r}x its FFTs ({fmt_time(t)} ms vs {fmt_time(bt)} ms).")
                r = f"**{r}**"
            table.add(n, f"`{name}`", fmt_time(t), fmt_spread(t), t.repeats, base, fmt_time(bt), r,
                      fmt_mib(t.peak_bytes), fmt_mib(bt.peak_bytes))


# peer -> (library, matched wavemoire kernel, what it computes)
PEERS = {
    "LightPipes Forvard": ("LightPipes", "fresnel_transfer[periodic]", "Fresnel transfer fn, N^2, periodic"),
    "LightPipes Fresnel": ("LightPipes", "fresnel_transfer", "Fresnel convolution, (2N)^2"),
    "diffractsim ASM": ("diffractsim", "asm[periodic]", "angular spectrum, N^2, no band limit"),
}


def peer_propagator(name: str, libs: dict, u0: np.ndarray):
    """A call propagating ``u0`` by Z_SAME_GRID with the peer in complex128 (set-up outside it), returning the field."""
    n, u = u0.shape[0], u0.astype(np.complex128)
    if name.startswith("LightPipes"):
        lp = libs["LightPipes"]
        field = lp.Begin(n * DX, WAVELENGTH, n)  # pitch size / N, centred like wavemoire
        field.field = u
        prop = lp.Forvard if name.endswith("Forvard") else lp.Fresnel
        return lambda: prop(field, Z_SAME_GRID).field  # a new Field; the input is not modified
    # diffractsim: only the numpy ("CPU") backend; propagate() replaces sim.E, so each call restarts from the input.
    ds = libs["diffractsim"]
    ds.set_backend("CPU")
    sim = ds.MonochromaticField(WAVELENGTH, n * DX, n * DX, n, n)

    def call():
        sim.E = u
        sim.propagate(Z_SAME_GRID)
        return sim.E

    return call


def time_peer(name: str, libs: dict, n: int, repeats: int, budget: float, earlier: dict) -> Timing:
    """Time one peer at size ``n``, unless the N^2 log N extrapolation of its last time in ``earlier`` is too long."""
    timed = [(m, t.median_s) for (p, m), t in earlier.items() if p == name and t.median_s is not None]
    if timed:
        n0, t0 = timed[-1]
        predicted = t0 * (n / n0) ** 2 * np.log2(n) / np.log2(n0)
        if predicted > PEER_LIMIT:
            return Timing(None, note=f"skipped: predicted {predicted:.0f} s > {PEER_LIMIT:.0f} s")
    try:
        call = peer_propagator(name, libs, aperture(n))
        t0 = time.perf_counter()
        call()  # warm-up, also the test of the time limit
        warm = time.perf_counter() - t0
        if warm > PEER_LIMIT:
            return Timing(warm, 1, note=f"one call only: {warm:.0f} s > {PEER_LIMIT:.0f} s")
        ((median, k, spread),) = median_times([call], repeats, budget, warm=[warm])
        tracemalloc.start()  # the peak of one call, plus the complex128 input field already allocated
        try:
            call()
            peak = tracemalloc.get_traced_memory()[1] + 16 * n * n
        finally:
            tracemalloc.stop()
    except Exception as e:  # a broken optional peer must not stop the benchmark
        return Timing(None, note="skipped: out of memory" if isinstance(e, MemoryError) else f"failed: {error_text(e)}")
    return Timing(median, k, spread, peak)


def part_peers(args, repeats, budget, report, data):
    libs = {}
    for lib in ("LightPipes", "diffractsim"):
        try:
            libs[lib] = importlib.import_module(lib)
        except Exception:  # optional (and a broken install is as good as none)
            report.note(f"{lib} is not installed: its rows are missing.")
    names = [peer for peer, (lib, _, _) in PEERS.items() if lib in libs]
    if not names:
        report.section("Peers", "No peer library is installed (LightPipes, diffractsim are optional).")
        return
    report.section(
        "Peers", f"Peers ({', '.join(f'{lib} {importlib.metadata.version(lib)}' for lib in libs)}) run in numpy "
        "complex128, their default (LightPipes' complex64 option is slower, it mixes dtypes in place; diffractsim's "
        f"numpy backend is float64 throughout), at z = {Z_SAME_GRID * 1e3:g} mm on the same field: wall-clock "
        "medians after a warm-up, set-up excluded; skipped at a size where the predicted (N^2 log N) or warm-up time "
        f"exceeds {PEER_LIMIT:g} s. `wm/peer` < 1: wavemoire is faster; `matched`: the wavemoire kernel doing the "
        "same computation (from the kernels part), `padded`: the default kernel of the same physics (2x zero "
        "padding, band limit). Peer memory: tracemalloc peak of one call + the input field (a lower bound: FFT "
        "scratch outside Python's allocator is not seen).",
    )
    table = report.table(["N", "peer", "what", "time (ms)", "x", "matched wm kernel", "wm (ms)", "wm/peer",
                          "padded wm/peer", "peer MiB", "wm MiB", "note"], "rllrrlrrrrrl")
    report.section(f"Agreement with wavemoire (N = {AGREEMENT_N}, z = {Z_SAME_GRID * 1e3:g} mm)",
                   "Relative L2 of the intensity, and of the complex field after removing the best global phase.",
                   level=3)
    agree = report.table(["peer", "wm kernel", "intensity rel. L2", "field rel. L2", "note"], "llrrl")
    u0 = aperture(AGREEMENT_N)
    for peer in names:
        kernel = PEERS[peer][1]
        with sampling_notes(report.note, f"agreement N={AGREEMENT_N}"):
            ref = np.asarray(jax.jit(KERNELS[kernel][0])(jnp.asarray(u0), jnp.float32(Z_SAME_GRID)), np.complex128)
        try:
            got = np.asarray(peer_propagator(peer, libs, u0)())
        except Exception as e:  # a broken optional peer must not stop the benchmark
            report.note(f"{peer}: agreement check failed ({error_text(e)}).")
            continue
        f_err, f_conj = (rel_l2(helpers.remove_global_phase(g, ref), ref) for g in (got, np.conj(got)))
        note = f"conjugate convention (field error with conj: {f_conj:.2e})" if f_conj < 0.5 * f_err else ""
        agree.add(peer, f"`{kernel}`", f"{rel_l2(np.abs(got) ** 2, np.abs(ref) ** 2):.2e}", f"{f_err:.2e}", note)
    kernels, peers = data.get("kernels", {}), data.setdefault("peers", {})  # (name, N) -> Timing
    for n in QUICK_SIZES if args.quick else SIZES:
        for peer in names:
            pt = peers[peer, n] = time_peer(peer, libs, n, repeats, budget, peers)
            _, kernel, what = PEERS[peer]
            kt, padded = kernels.get((kernel, n)), kernel.replace("[periodic]", "")
            pad = "(same)" if padded == kernel else fmt_ratio(kernels.get((padded, n)), pt)
            table.add(n, peer, what, fmt_time(pt), pt.repeats or None, f"`{kernel}`", fmt_time(kt), fmt_ratio(kt, pt),
                      pad, fmt_mib(pt.peak_bytes), fmt_mib(kt.peak_bytes if kt else None), pt.note)


def plot(data, path) -> None:
    plt = pyplot()
    import matplotlib.ticker

    def line(ax, timings: dict, name: str, style: str, **kwargs):
        pts = sorted((n, t.median_s) for (k, n), t in timings.items() if k == name and t.median_s is not None)
        ax.plot([p[0] for p in pts], [p[1] for p in pts], style, **kwargs)

    kernels, baselines, peers = (data.get(key, {}) for key in ("kernels", "baselines", "peers"))
    sizes = sorted({n for _, n in [*kernels, *peers]})
    if not sizes:  # nothing measured (a log axis cannot be empty)
        return
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(13, 5.2), sharey=True)
    colours = {k: f"C{i}" for i, k in enumerate(KERNELS)}
    for k in KERNELS:
        line(ax1, kernels, k, "o-", color=colours[k], label=k)
    # a baseline shared by several kernels is drawn once, in its first kernel's colour
    for b in dict.fromkeys(base for _, _, base in KERNELS.values()):
        ks = [k for k, (_, _, base) in KERNELS.items() if base == b]
        line(ax1, baselines, ks[0], "s--", color=colours[ks[0]], alpha=0.7, label=f"FFTs {b} (for {', '.join(ks)})")
    for p in dict.fromkeys(name for name, _ in peers):
        kernel = PEERS[p][1]
        line(ax2, peers, p, "^:", label=p, lw=2)
        line(ax2, kernels, kernel, "o-", color=colours[kernel], alpha=0.6, label=f"wm {kernel}")
    for ax, title in ((ax1, "wavemoire kernels (solid) and their bare FFTs (dashed)"),
                      (ax2, "peers (dotted) vs matched wavemoire kernels")):
        ax.set_title(title)
        ax.set_xscale("log", base=2)
        ax.set_xticks(sizes, [str(n) for n in sizes])
        ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
        ax.set_yscale("log")
        ax.set_xlabel("N (grid N x N)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    ax1.set_ylabel("median time (s)")
    fig.suptitle(f"propagation, complex64 JAX CPU ({os.cpu_count()} CPUs) vs numpy peers")
    fig.tight_layout()
    save_plot(fig, path, dpi=110)


PARTS = {"kernels": part_kernels, "peers": part_peers}


def main(argv=None) -> None:
    jax.config.update("jax_enable_x64", False)  # complex64 / float32 throughout
    run_parts(__doc__, "propagation", "Propagation benchmark", PARTS, plot,
              f"Field: circular aperture of diameter N dx / 3, dx = {DX * 1e6:g} um, wavelength = {WAVELENGTH * 1e9:g} "
              f"nm, complex64 (x64 off). z = {Z_SAME_GRID * 1e3:g} mm for `asm` / `fresnel_transfer` (and the "
              "peers); z = 1.1 N dx^2 / wavelength for `fresnel` / `fresnel_zoom` (output N x N at pitch dx). Times: "
              "medians of up to `--repeats` calls (5; `--quick` 3) after a warm-up, compile excluded, "
              "`block_until_ready`; x = calls timed (fewer when a case would exceed its budget); spread = (max - min) "
              "/ median. Each kernel and its FFT baseline are timed in alternation, so their ratio is steadier than "
              "either time on this shared machine.",
              quick_help="smoke test: N = 256 512", budget=(30.0, 30.0), argv=argv)


if __name__ == "__main__":
    main()
