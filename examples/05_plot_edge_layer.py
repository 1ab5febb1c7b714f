r"""The edge layer of fast turnover

At large $\lambda$ the optimum is a standing pattern whose active force $f_1 = -\partial_y s_1$
concentrates in a layer of width $\lambda^{-1/2}$ at the edges, where it grows like
$\lambda^{1/4}$. In the stretched coordinate $\xi = \sqrt\lambda\,(1/2 - y)$ the profiles of the
continuum optima at different $\lambda$ fall on one curve. Points are placed by distance to the
edge, so the layer is resolved at every $\lambda$.
"""
import os
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import gaitsearch as gs
from gaitsearch import plots
from gaitsearch.provenance import output_dir

QUICK = os.environ.get("GAITSEARCH_RESOLUTION") == "quick"
lams = [1e4, 1e6] if QUICK else [1e4, 1e6, 1e8, 1e10]

plots.style()
fig, axes = plt.subplots(1, 2, figsize=(8.5, 3.3), layout="constrained")
for lam in lams:
    ctrl = gs.continuum_optimum(lam).control
    xi = np.geomspace(1e-3, 30.0, 200)
    d = xi / np.sqrt(lam)                                   # distance to the edge y = 1/2
    side = np.ones_like(d)
    S1, _ = ctrl.complex_fields(None, 1, side, d)           # d_y s1 = -f1, harmonic 1
    _, U = ctrl.complex_fields(None, 0, side, d)
    label = rf"$\lambda = 10^{{{np.log10(lam):.0f}}}$"
    axes[0].plot(xi, np.abs(S1[0]) * lam**-0.25, label=label)
    axes[1].plot(xi, np.abs(U[0]), label=label)
axes[0].set(xscale="log", xlabel=r"$\xi = \sqrt{\lambda}\,(1/2 - y)$",
            ylabel=r"$|F_1|\,\lambda^{-1/4}$", title=r"active force: one curve in $\xi$")
axes[1].set(xscale="log", xlabel=r"$\xi = \sqrt{\lambda}\,(1/2 - y)$", ylabel=r"$|U_1|$",
            title=r"chemical control")
for ax in axes:
    ax.axvline(1.0, color="0.6", ls=":", lw=1)
    ax.legend(fontsize=8)
plots.panel_labels(axes)
output_dir().mkdir(parents=True, exist_ok=True)
fig.savefig(output_dir() / f"{Path(__file__).stem}.png", dpi=110)
plt.close(fig)
