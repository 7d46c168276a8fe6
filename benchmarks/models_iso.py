"""Part 5 of ``benchmarks/models.py`` run on its own: the ISO 9241-303 optimisation of a metal mesh's angle.

What is measured
----------------
A 10 µm metal mesh (170 µm) 0.2 mm over a white PenTile, incoherent, a 2 mm pupil at 0.3 m (a bright white
screen's; the 3 mm default's wider band makes each evaluation about 3x dearer), rtol 0.05: ``optimize`` of its angle in
[0°, 45°] with ``objective="iso"`` (one start, a 12-cell landscape): the start's and the optimum's smooth and exact
worst ratios, the worst component of each, the landscape (table and plot) and the run time.
"""

from __future__ import annotations

import jax

jax.config.update("jax_enable_x64", True)

from _bench import run_parts  # noqa: E402
from models import iso, plot  # noqa: E402

if __name__ == "__main__":
    run_parts(__doc__, "models_iso", "Real displays: an ISO 9241-303 optimisation of a metal mesh's angle",
              {"iso": iso}, plot, "rtol 0.05 (the white incoherent closed form over a landscape, then BFGS).",
              quick_help="a coarser landscape", budget=None, repeats=False)
