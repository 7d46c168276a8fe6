"""The jobs behind ``wavemoire sweep`` and ``wavemoire optimize``: run on a scene, then write arrays (npz), a plot
(PNG) and a JSON summary into a folder atomically (:func:`wavemoire.app.io.write_folder`)."""

from __future__ import annotations

import math
import time

import numpy as np

from .io import json_text, npz_writer, write_folder

__all__ = ["parse_range", "parse_bounds", "run_sweep", "run_optimize", "SWEEP_OUTPUTS", "OPTIMIZE_OUTPUTS"]

SWEEP_OUTPUTS = ("sweep.npz", "sweep.png", "summary.json")
OPTIMIZE_OUTPUTS = ("design.npz", "optimize.png", "summary.json")


def _number(what: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{what}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"{what}: {text!r} is not a finite number")
    return value


def parse_range(what: str, text: str) -> np.ndarray:
    """``START:STOP:COUNT`` -> ``COUNT`` evenly spaced values from START to STOP inclusive (``COUNT >= 1``; one
    value needs ``START == STOP`` or COUNT 1)."""
    parts = text.split(":")
    if len(parts) != 3:
        raise ValueError(f"{what}: expected START:STOP:COUNT; got {text!r}")
    start, stop = _number(what, parts[0]), _number(what, parts[1])
    try:
        count = int(parts[2])
    except ValueError:
        raise ValueError(f"{what}: COUNT must be an integer; got {parts[2]!r}") from None
    if count < 1:
        raise ValueError(f"{what}: the range {text!r} is empty (COUNT must be >= 1)")
    return np.linspace(start, stop, count)


def parse_bounds(what: str, text: str) -> tuple[float, float]:
    """``LO:HI`` with ``LO < HI``."""
    parts = text.split(":")
    if len(parts) != 2:
        raise ValueError(f"{what}: expected LO:HI; got {text!r}")
    lo, hi = _number(what, parts[0]), _number(what, parts[1])
    if not lo < hi:
        raise ValueError(f"{what}: LO must be below HI; got {text!r}")
    return lo, hi


def _json(path, info):
    path.write_text(json_text(info, failed_as_null=True))


def _save_figure(fig):
    def write(path):
        fig.savefig(path, format="png", dpi=110)

    return write


def run_sweep(scene, axes: dict, out, *, quantity: str = "visibility", progress: bool = True) -> tuple[list, dict]:
    """Sweep ``axes`` (``{name: values}``, SI; ``view_angle`` in radians) and write ``sweep.npz``, ``sweep.png`` and
    ``summary.json`` into ``out``; returns ``(paths, summary)``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .scene_file import scene_dict
    from ..optimizer.sweep import sweep

    t0 = time.perf_counter()
    result, info = sweep(scene, quantity=quantity, progress=progress, info=True, **axes)
    seconds = time.perf_counter() - t0
    v = result if quantity == "visibility" else result["visibility"][..., 0]
    names = list(axes)
    values = {f"axis{i}": np.asarray(a) for i, a in enumerate(axes.values())}
    best = np.unravel_index(int(np.argmin(v)), v.shape)
    worst = np.unravel_index(int(np.argmax(v)), v.shape)

    def at(index):
        return {name: np.asarray(axes[name])[i].tolist() for name, i in zip(names, index)}

    summary = {"scene": scene_dict(scene), "quantity": quantity, "axes": names,
               "axis_values": {n: np.asarray(a).tolist() for n, a in axes.items()},
               "visibility_min": float(v[best]), "at_min": at(best), "visibility_max": float(v[worst]),
               "at_max": at(worst), "seconds": seconds, "devices": list(info.devices), "processes": info.processes,
               "chunks": info.chunks, "units": "SI: metres, radians; visibility in multiples of the detection "
               "threshold (Barten CSF)"}
    arrays = dict(values, visibility=np.asarray(v), names=np.asarray(names))
    if quantity == "peaks":
        arrays.update({f"peaks_{k}": np.asarray(x) for k, x in result.items()})

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    if v.ndim == 1 or v.size == v.shape[0]:
        x = np.asarray(list(axes.values())[0])
        x = x[:, 0] if x.ndim == 2 else x
        ax.plot(np.degrees(x) if names[0] == "view_angle" else x, v.ravel(), ".-")
        ax.set_xlabel(names[0] + (" θ (deg)" if names[0] == "view_angle" else ""))
        ax.set_ylabel("moiré visibility")
        ax.set_yscale("log")
    else:
        image = np.log10(v.reshape(v.shape[0], v.shape[1], -1).min(axis=2))
        a0, a1 = (np.asarray(list(axes.values())[i]) for i in range(2))
        a0, a1 = (a[:, 0] if a.ndim == 2 else a for a in (a0, a1))
        mesh = ax.pcolormesh(a1, a0, image, shading="nearest")
        fig.colorbar(mesh, ax=ax, label="log10 visibility" + (" (min over the other axes)" if v.ndim > 2 else ""))
        ax.set_xlabel(names[1])
        ax.set_ylabel(names[0])
    ax.set_title(f"moiré visibility, min {float(v[best]):.3g}")
    fig.tight_layout()
    paths = write_folder(out, {"sweep.npz": npz_writer(arrays, "sweep.npz", failed_as_mask=True),
                               "sweep.png": _save_figure(fig),
                               "summary.json": lambda p: _json(p, summary)})
    plt.close(fig)
    return paths, summary


def run_optimize(scene, params: list[str], bounds: list, out, *, starts: int = 8, grid: int | None = None,
                 max_steps: int = 64, render_images: bool = True, progress: bool = True) -> tuple[list, object]:
    """Optimise and write ``design.npz``, ``optimize.png`` (the landscape with the starts and the best start's
    iterates; the retinal images before and after) and ``summary.json`` into ``out``; returns ``(paths, design)``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..layers.render import render
    from .scene_file import scene_dict
    from ..optimizer.optimize import optimize

    design = optimize(scene, params, bounds, starts=starts, grid=grid, max_steps=max_steps, progress=progress)
    images = []
    if render_images:
        from .render_job import image

        images = [image(render(s)) for s in (scene, design.scene)]
    summary = design.summary()
    summary.update({"scene_before": scene_dict(scene), "scene_after": scene_dict(design.scene),
                    "units": "SI: metres, radians; visibility in multiples of the detection threshold (Barten CSF)"})
    land = design.landscape
    arrays = {f"axis{i}": a for i, a in enumerate(land["axes"])}
    arrays.update(landscape=land["visibility"], trajectory=design.trajectory, value=design.value,
                  bounds=design.bounds, params=np.asarray(design.params),
                  **{f"start_{k}": np.asarray(v) for k, v in design.starts.items()})

    panels = 1 + len(images)
    fig, axes = plt.subplots(1, panels, figsize=(4.6 * panels, 4.2))
    axes = np.atleast_1d(axes)
    ax = axes[0]
    v = land["visibility"]
    if v.ndim == 1:
        ax.plot(land["axes"][0], v, ".-", label="coarse sweep")
        ax.plot(design.trajectory[:, 0], np.interp(design.trajectory[:, 0], land["axes"][0], v), "r.-",
                label="best start")
        ax.set_yscale("log")
        ax.set_xlabel(design.params[0])
        ax.set_ylabel("visibility")
        ax.legend()
    else:
        image2d = np.log10(v.reshape(v.shape[0], v.shape[1], -1).min(axis=2))
        mesh = ax.pcolormesh(land["axes"][1], land["axes"][0], image2d, shading="nearest")
        fig.colorbar(mesh, ax=ax, label="log10 visibility")
        ax.plot(design.starts["x0"][:, 1], design.starts["x0"][:, 0], "w+", label="starts")
        ax.plot(design.trajectory[:, 1], design.trajectory[:, 0], "r.-", label="best start")
        ax.set_xlabel(design.params[1])
        ax.set_ylabel(design.params[0])
        ax.legend(fontsize=7)
    ax.set_title(f"visibility {design.visibility_before:.3g} -> {design.visibility_after:.3g}")
    for a, img, title in zip(axes[1:], images, ("retina before", "retina after")):
        a.imshow(img, cmap="gray")
        a.set_title(title)
        a.set_axis_off()
    fig.tight_layout()
    paths = write_folder(out, {"design.npz": npz_writer(arrays, "design.npz", failed_as_mask=True),
                               "optimize.png": _save_figure(fig),
                               "summary.json": lambda p: _json(p, summary)})
    plt.close(fig)
    return paths, design
