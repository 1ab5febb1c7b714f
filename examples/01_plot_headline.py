r"""The answer: the continuum optimum P2*(lambda)

The best performance over every admissible control ($C_2 = 1/2$, amplitude at most 1) against
the paper's 8-coefficient ansatz. At slow turnover the optimum is the travelling wave,
$P_2^* = 1/(4\pi) + a\lambda$ with $a = -1/(8\pi^3)$; it dips near $\lambda = 14$, then rises
without bound as $c\,\lambda^{1/4}$, where the ansatz saturates at $0.4444$. The figure is drawn
from the committed tables in `data/` by `gaitsearch.plots.headline`.
"""
from pathlib import Path

import matplotlib.pyplot as plt

from gaitsearch import plots
from gaitsearch.provenance import output_dir

DATA = Path(__file__).resolve().parents[1] / "data"
fig = plots.headline(**plots.headline_tables(DATA))
output_dir().mkdir(parents=True, exist_ok=True)
fig.savefig(output_dir() / f"{Path(__file__).stem}.png", dpi=110)
plt.close(fig)
