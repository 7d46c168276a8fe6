"""Part 3 of ``benchmarks/models.py`` run on its own (the full script takes half an hour): the incoherent
quadrature's error against time. Part 5, the ISO optimisation, is ``benchmarks/models_iso.py``.

What is measured
----------------
**3.** The paper's stack (ITO film over a green PenTile, 0.5 mm, 3 mm pupil at 0.3 m), incoherent, at the default
``rtol``: the spacing of the emitter directions in widths of the pupil's soft edge (``selection.NODE_SPACING``, the
default 1.0) from 2 to 0.25; V, its error against a spacing of 0.125, the embedded estimate (selection and half
grid together) and the time of one evaluation (jitted, compile excluded, the best of three).
"""

from __future__ import annotations

import jax

jax.config.update("jax_enable_x64", True)

from _bench import run_parts  # noqa: E402
from models import plot, quadrature  # noqa: E402

if __name__ == "__main__":
    run_parts(__doc__, "models_extra", "Real displays: the incoherent quadrature, error against time",
              {"quadrature": quadrature}, plot, "The defaults a user gets but the quadrature's spacing.",
              quick_help="one timed call", budget=None, repeats=False)
