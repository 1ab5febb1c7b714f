r"""Movie: the optimal gait from lambda = 0 to 1e12

One frame per $\lambda$: the continuum optimum $P_2^*$ against the ansatz, the travelling
fractions, the maps of $s_1$ and $u_1$ over one period, and the first harmonic of $f_1$ and
$u_1$ near the front edge against the distance to it, where the layer of width
$\lambda^{-1/2}$ (dotted) narrows from the whole body to a millionth of it.
"""
import os
from pathlib import Path

from gaitsearch import plots
from gaitsearch.provenance import output_dir

QUICK = os.environ.get("GAITSEARCH_RESOLUTION") == "quick"
lams = (0.0, 100.0, 1e6) if QUICK else plots.DEFAULT_LAMBDAS
output_dir().mkdir(parents=True, exist_ok=True)
plots.animate_lambda(output_dir() / f"{Path(__file__).stem}.gif", lams, dpi=40 if QUICK else 80,
                     **(dict(Nt=8, Ny=41, Nd=20) if QUICK else {}))
