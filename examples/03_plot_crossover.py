r"""Travelling or standing: the crossover

The travelling fraction of the optimal active stress $s_1$ (1: a wave travelling towards $+y$,
0: a standing wave) against $\lambda$, for the continuum optimum, beside the ansatz's order
parameter $\theta/(1 - 1/\sqrt 2)$, from the committed tables `data/continuum.csv` and
`data/optP2.csv`. Both switch from travelling to standing continuously, between $\lambda = 10$
and a few hundred, across the dip of $P_2^*$, at about the same $\lambda$ (the numbers:
[the continuum optimum](../results/continuum.md)).
"""
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from gaitsearch import plots
from gaitsearch.provenance import output_dir

DATA = Path(__file__).resolve().parents[1] / "data"
cont = pd.read_csv(DATA / "continuum.csv")
cont = cont[(cont.status == "converged") & (cont.lam > 0)]
ans = pd.read_csv(DATA / "optP2.csv")
ans = ans[ans.lam > 0]

plots.style()
fig, axes = plt.subplots(1, 2, figsize=(8.5, 3.3), layout="constrained")
axes[0].plot(cont.lam, cont.travelling_s, "o-", ms=3, label=r"continuum, $s_1$")
axes[0].plot(cont.lam, cont.travelling_u, "s--", ms=3, label=r"continuum, $u_1$")
axes[0].plot(ans.lam, ans.theta / (1 - 1 / np.sqrt(2)), "-", color="C1",
             label=r"ansatz, $\theta/(1 - 1/\sqrt{2})$ of $s_1$")
axes[0].set(xscale="log", xlabel=r"$\lambda$", ylabel="travelling measure",
            title="travelling (1) or standing (0)")
axes[0].legend(fontsize=8)
near = cont[(cont.lam > 1) & (cont.lam < 1e3)]
axes[1].plot(near.lam, near.P2, "o-", ms=3, label=r"$P_2^*$")
axes[1].plot(near.lam, near.travelling_s * near.P2.max(), ":", color="0.4",
             label=r"travelling fraction of $s_1$ (scaled)")
axes[1].set(xscale="log", xlabel=r"$\lambda$", ylabel=r"$P_2^*$", title="near the dip")
axes[1].legend(fontsize=8)
plots.panel_labels(axes)
output_dir().mkdir(parents=True, exist_ok=True)
fig.savefig(output_dir() / f"{Path(__file__).stem}.png", dpi=110)
plt.close(fig)
