"""The main job behind ``wavemoire render``: render a scene, measure its moiré, and write ``retina.npz``,
``retina.png`` and ``summary.json`` into a folder, atomically (nothing is written until everything is computed; a new
folder appears whole, by one rename; files in an existing folder are each replaced whole)."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from .._io import check_writable, write_folder
from ..color import srgb
from .measure import spectrum_peaks
from .render import Retina, render
from .scene_file import scene_dict

__all__ = ["OUTPUTS", "run_render", "summary", "write_outputs", "check_output_dir"]

OUTPUTS = ("retina.npz", "retina.png", "summary.json")


def check_output_dir(path) -> Path:
    """Refuse an output folder that cannot be written, before any work (nothing is created here)."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out must be a folder; {str(out)!r} is a file")
    check_writable(out)
    return out


def image(retina: Retina) -> np.ndarray:
    """The retinal image upright, as the viewer perceives it (the eye inverts it; rows top to bottom are +y to -y):
    grey uint8 for one channel (linear, brightest = 255), sRGB for several (:func:`~wavemoire.srgb`)."""
    intensity = np.asarray(retina.intensity, float)[:, :, ::-1]
    lit = [i for i, e in enumerate(retina.plan.emitters) if e]
    if len(lit) == 1:
        grey = intensity[lit[0]]
        return np.round(255 * np.clip(grey / max(grey.max(), 1e-300), 0, 1)).astype(np.uint8)
    return srgb(intensity, retina.wavelengths)


def summary(scene, retina: Retina, seconds: float) -> dict:
    """JSON-ready: the scene as loaded (SI), the plan, the run time, the predicted and measured moiré."""
    plan = retina.plan
    peaks = spectrum_peaks(retina)

    def beat(b):
        return {"period": b.period, "orientation": b.orientation, "frequency": list(b.frequency),
                "amplitude": b.amplitude, "layers": list(b.layers)}

    def peak(p):
        return {"period": p.period, "orientation": p.orientation, "frequency": list(p.frequency),
                "contrast": p.contrast}

    return {
        "scene": scene_dict(scene),
        "plan": plan.as_dict(),
        "seconds": seconds,
        "units": "SI: metres, radians; frequencies cycles/m on the front plane (the layer nearest the eye); "
                 "periods and orientations of the moiré on the front plane; retina pitch on the retina",
        "moire": {
            "predicted": beat(plan.beats[0]) if plan.beats else None,
            "measured": peak(peaks[0]) if peaks else None,
            "predicted_beats": [beat(b) for b in plan.beats],
            "measured_peaks": [peak(p) for p in peaks],
            "low_frequency_limit": plan.low_frequency,
        },
    }


def run_render(scene, *, key=None, progress: bool = True):
    """Render with a progress bar (shown for renders that take more than 2 seconds); ``(retina, seconds)``."""
    from tqdm.auto import tqdm

    t0 = time.perf_counter()
    with tqdm(total=len(scene.wavelengths), desc="render", unit="channel", delay=2.0, disable=not progress) as bar:
        retina = render(scene, key=key, progress=lambda i: bar.update(1))
        retina.intensity.block_until_ready()
    return retina, time.perf_counter() - t0


def write_outputs(out, retina: Retina, info: dict) -> list[Path]:
    """Write the three outputs into the folder ``out``, atomically (:func:`wavemoire._io.write_folder`)."""
    from skimage import io

    png = image(retina)

    def npz(path):
        with open(path, "wb") as fh:
            np.savez(fh, intensity=np.asarray(retina.intensity), dx=float(retina.dx),
                     wavelengths=np.asarray(retina.wavelengths))

    return write_folder(out, {"retina.npz": npz,
                              "retina.png": lambda path: io.imsave(path, png, check_contrast=False),
                              "summary.json": lambda path: path.write_text(json.dumps(info, indent=2,
                                                                                       allow_nan=True) + "\n")})
