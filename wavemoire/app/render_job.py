"""The main job behind ``wavemoire render``: render a scene, measure its moiré, weigh it (the closed-form
visibility with its estimated error, where the scene has one), and write ``retina.npz``, ``retina.png``, ``moire.png``
and ``summary.json`` into a folder, atomically (nothing is written until everything is computed; a new
folder appears whole, by one rename; files in an existing folder are each replaced whole)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from .io import check_writable, json_text, npz_writer, write_folder
from ..color import srgb
from ..moire.measure import spectrum_peaks
from ..layers.render import Retina, render
from .scene_file import scene_dict

__all__ = ["OUTPUTS", "run_render", "summary", "write_outputs", "check_output_dir", "closed_form_report"]

OUTPUTS = ("retina.npz", "retina.png", "moire.png", "summary.json")
COMPONENTS = 5


def check_output_dir(path) -> Path:
    """Refuse an output folder that cannot be written, before any work (nothing is created here)."""
    if not str(path).strip():
        raise ValueError("--out must name a folder; got an empty path (give --out . for the current folder)")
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


def closed_form_report(scene, model: str = "wave") -> dict:
    """The scene's closed-form visibility (threshold multiples, Barten's CSF) with its estimated error, its
    strongest components with theirs, and what the render leaves out of it (:meth:`~wavemoire.Plan.moire_error`); ``{"skipped": why}`` for a
    scene the closed form does not describe."""
    from ..moire.selection import ClosedFormTooLarge
    from ..moire.spectrum import check_scene
    from ..moire.visibility import iso_judgement, moire_peaks, visibility

    try:
        check_scene("render", scene)
    except ValueError as err:
        return {"skipped": str(err)}
    try:
        value, error = (float(x) for x in visibility(scene, error=True, model=model))
    except ClosedFormTooLarge as err:  # a near viewer's: the scene was rendered on the plane route
        return {"skipped": str(err)}
    rendered = scene.plan.moire_error()
    return {
        "model": model, "coherence": scene.coherence,
        "visibility": value, "error": error, "rtol": scene.rtol,
        "units": "multiples of the detection threshold (Barten 2003 CSF, 100 cd/m², 10°; V >= 1 is visible)"
                 + ("; a white screen's luminance (each lit channel relative to its mean, weighted by its share of "
                    "D65 white)" if sum(1 for e in scene.plan.emitters if e) > 1 else ""),
        "components": [p.as_dict() for p in moire_peaks(scene, count=COMPONENTS, model=model)],
        "iso": iso_judgement(scene, count=COMPONENTS, model=model),  # moire_peaks' compiled program
        "render": {"route": rendered["route"], "band": rendered["band"], "visibility": rendered["visibility"],
                   "error": rendered["error"],
                   "note": "the lattice route's image is the closed form's field (its moiré is the converged one, "
                           "'error' the closed form's estimate)" if rendered["band"] is None else
                           "the render synthesises the layers to this band; its moiré contrasts are those of the "
                           "band-limited stack, and 'error' is what the band leaves out of V"},
    }


def summary(scene, retina: Retina, seconds: float, model: str = "wave") -> dict:
    """JSON-ready: the scene as loaded (SI), the plan, the run time, the predicted and measured moiré, and the
    closed-form visibility with its estimated error (:func:`closed_form_report`)."""
    plan = retina.plan
    peaks = spectrum_peaks(retina)

    return {
        "scene": scene_dict(scene),
        "plan": plan.as_dict(),
        "seconds": seconds,
        "units": "SI: metres, radians; frequencies cycles/m on the front plane (the layer nearest the eye); "
                 "periods and orientations of the moiré on the front plane; retina pitch on the retina",
        "moire": {
            "predicted": plan.beats[0].as_dict() if plan.beats else None,
            "measured": peaks[0].as_dict() if peaks else None,
            "predicted_beats": [b.as_dict() for b in plan.beats],
            "measured_peaks": [p.as_dict() for p in peaks],
            "low_frequency_limit": plan.low_frequency,
        },
        "visibility": closed_form_report(scene, model),
    }


def run_render(scene, *, key=None, progress: bool = True, model: str = "wave"):
    """Render with a progress bar (shown for renders that take more than 2 seconds); ``(retina, seconds)``."""
    from tqdm.auto import tqdm

    t0 = time.perf_counter()
    with tqdm(total=len(scene.wavelengths), desc="render", unit="channel", delay=2.0, disable=not progress) as bar:
        retina = render(scene, key=key, progress=lambda i: bar.update(1), model=model)
        retina.intensity.block_until_ready()
    return retina, time.perf_counter() - t0


def moire_figure(retina: Retina, moire: np.ndarray, info: dict):
    """The eye-visible moiré (percent of the mean) on the front layer's coordinates (mm), a diverging colormap
    centred on zero, titled with the strongest component's period and orientation and the visibility."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ny, nx = moire.shape
    p = retina.plan.dx * 1e3
    extent = [(-(nx // 2) - 0.5) * p, (nx - nx // 2 - 0.5) * p, (-(ny // 2) - 0.5) * p, (ny - ny // 2 - 0.5) * p]
    # The colour scale from the inner 90 % (the window's edges darken over the light's spread across the gaps).
    inner = moire[ny // 20: ny - ny // 20, nx // 20: nx - nx // 20]
    limit = max(float(np.percentile(np.abs(inner), 99.5)) * 100, 1e-12)
    lit = [i for i, e in enumerate(retina.plan.emitters) if e]
    colour = len(lit) > 1
    fig, axes = plt.subplots(1, 2 if colour else 1, figsize=(12.4 if colour else 6.4, 5.2), squeeze=False)
    ax = axes[0, 0]
    im = ax.imshow(moire * 100, origin="lower", extent=extent, cmap="RdBu_r", vmin=-limit, vmax=limit)
    fig.colorbar(im, ax=ax, label="moiré: " + ("luminance" if colour else "intensity") + " relative to the mean (%)")
    for a in axes[0]:
        a.set_xlabel("x on the front layer (mm)")
        a.set_ylabel("y on the front layer (mm)")
    if colour:  # the moiré's colour on a white screen, in sRGB, its contrast stretched by a stated gain
        per = np.stack([np.asarray(retina.moire(channel=i), float) if i in lit else np.zeros_like(moire)
                        for i in range(len(retina.wavelengths))])
        gain = 0.5 / max(float(np.percentile(np.abs(per[lit][:, ny // 20: ny - ny // 20, nx // 20: nx - nx // 20]),
                                             99.5)), 1e-12)
        rgb = srgb(np.clip(1 + gain * per, 0, None) * np.array([1.0 if i in lit else 0.0 for i in range(len(per))]
                                                            )[:, None, None], retina.wavelengths)
        axes[0, 1].imshow(rgb, origin="lower", extent=extent)
        axes[0, 1].set_title(f"the moiré's colour on a white screen (sRGB), contrast x{gain:.3g}", fontsize=9)
    report = info.get("visibility", {})
    if report.get("components"):
        c = report["components"][0]
        title = (f"strongest moiré: period {c['period'] * 1e3:.3g} mm at {np.degrees(c['orientation']):.1f}°; "
                 f"visibility {report['visibility']:.3g} ± {report['error']:.2g}")
    elif info["moire"]["measured"]:
        m = info["moire"]["measured"]
        title = f"moiré: period {m['period'] * 1e3:.3g} mm at {np.degrees(m['orientation']):.1f}° (measured)"
    else:
        title = "moiré: none measured"
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return fig


def write_outputs(out, retina: Retina, info: dict) -> list[Path]:
    """Write the four outputs into the folder ``out``, atomically (:func:`wavemoire.app.io.write_folder`)."""
    from skimage import io

    png = image(retina)
    moire = np.asarray(retina.moire(), float)
    fig = moire_figure(retina, moire, info)

    npz = npz_writer(dict(intensity=np.asarray(retina.intensity), dx=float(retina.dx),
                          wavelengths=np.asarray(retina.wavelengths), moire=moire, moire_dx=float(retina.plan.dx)),
                     "retina.npz")

    def figure(path):
        import matplotlib.pyplot as plt

        try:
            fig.savefig(path, format="png", dpi=110)
        finally:
            plt.close(fig)

    return write_folder(out, {"retina.npz": npz,
                              "retina.png": lambda path: io.imsave(path, png, check_contrast=False),
                              "moire.png": figure,
                              "summary.json": lambda path: path.write_text(json_text(info))})
