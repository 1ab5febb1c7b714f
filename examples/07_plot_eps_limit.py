r"""The weak-actuation limit: the mean velocity over eps^2 tends to P2

The full model's mean velocity $\langle V\rangle$ divided by $\epsilon^2$ against the amplitude
$\epsilon$, for the travelling wave at $\lambda = 0$ and the continuum optimum at
$\lambda = 100$: it tends to the weak-actuation $P_2$ with a correction of order $\epsilon^2$
(right: the difference against $\epsilon^2$ on log axes).
"""
import math
import os
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import gaitsearch as gs
from gaitsearch import full_model, plots
from gaitsearch.provenance import output_dir

QUICK = os.environ.get("GAITSEARCH_RESOLUTION") == "quick"
epss = np.array([0.1, 0.4] if QUICK else [0.05, 0.1, 0.2, 0.4, 0.8, 1.2])
cases = [("travelling wave, $\\lambda = 0$", gs.limits.travelling_wave(), 0.0,
          1 / (4 * math.pi))]
g = gs.continuum_optimum(100.0)
cases.append(("continuum optimum, $\\lambda = 100$", g.control, 100.0, g.P2_discrete))

plots.style()
fig, axes = plt.subplots(1, 2, figsize=(8.5, 3.3), layout="constrained")
for k, (label, ctrl, lam, P2) in enumerate(cases):
    ratio = np.array([full_model.mean_velocity(ctrl, lam, e) / e**2 for e in epss])
    axes[0].plot(epss, ratio / P2, "o-", color=f"C{k}", label=label)
    axes[1].loglog(epss, np.abs(ratio - P2) / P2, "o-", color=f"C{k}", label=label)
axes[1].loglog(epss, 0.05 * epss**2, ":", color="0.4", label=r"$\propto \varepsilon^2$")
axes[0].axhline(1.0, color="0.6", lw=0.8)
axes[0].set(xlabel=r"$\varepsilon$", ylabel=r"$\langle V\rangle / (\varepsilon^2 P_2)$",
            title="full model over weak theory")
axes[1].set(xlabel=r"$\varepsilon$", ylabel=r"$|\langle V\rangle/\varepsilon^2 - P_2| / P_2$",
            title="the correction")
for ax in axes:
    ax.legend(fontsize=8)
plots.panel_labels(axes)
output_dir().mkdir(parents=True, exist_ok=True)
fig.savefig(output_dir() / f"{Path(__file__).stem}.png", dpi=110)
plt.close(fig)
