r"""Movie: the optimum of fast turnover crawls

The continuum optimum of $\lambda = 10^4$ in motion, from the full nonlinear model at
$\epsilon = 0.5$. A standing pattern (vertical bands in the density map) with dense edges,
built in a layer of width $\lambda^{-1/2} = 0.01$; the body advances in steps, twice a period,
far faster than the travelling wave at the same cost.
"""
import os
from pathlib import Path

import gaitsearch as gs
from gaitsearch import plots
from gaitsearch.provenance import output_dir

QUICK = os.environ.get("GAITSEARCH_RESOLUTION") == "quick"
lam = 1e4
gait = gs.continuum_optimum(lam)
output_dir().mkdir(parents=True, exist_ok=True)
plots.animate(gait, lam, output_dir() / f"{Path(__file__).stem}.gif", eps=0.5, periods=2,
              frames_per_period=6 if QUICK else 24, dpi=40 if QUICK else 80)
