r"""Movie: the travelling wave crawls

The optimum of $\lambda = 0$ in motion, from the full nonlinear model at $\epsilon = 1$. The
density wave runs along the body towards $+y$ (oblique stripes in the map); the body rocks
within each period and creeps forward by $\langle V\rangle T$, about one percent of its length,
per period.
"""
import os
from pathlib import Path

import gaitsearch as gs
from gaitsearch import plots
from gaitsearch.provenance import output_dir

QUICK = os.environ.get("GAITSEARCH_RESOLUTION") == "quick"
output_dir().mkdir(parents=True, exist_ok=True)
plots.animate(gs.limits.travelling_wave(), 0.0, output_dir() / f"{Path(__file__).stem}.gif",
              eps=1.0, periods=2, frames_per_period=6 if QUICK else 24, dpi=40 if QUICK else 80)
