r"""The full model's density against the first-order theory

The full nonlinear model driven by $\epsilon s_1$, $\epsilon u_1$ at its periodic state: the
density $\rho(y, t)/\tilde\rho$ over one period and the edge velocity $V(t)$, for the continuum
optimum at $\lambda = 100$ and $\epsilon = 0.5$, beside the weak-actuation fields at the same
$\epsilon$, $1 + \epsilon (w_1 - s_1)$ and $\epsilon V_1 + \epsilon^2 P_2$, at the same points,
graded towards the edges (`gaitsearch.plots.gait_frames`).
"""
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import gaitsearch as gs
from gaitsearch import plots
from gaitsearch.provenance import output_dir

lam, eps = 100.0, 0.5
gait = gs.continuum_optimum(lam)
full = plots.gait_frames(gait, lam, eps, periods=1, frames_per_period=48)
weak = plots.gait_frames(gait, lam, eps, model="first-order", periods=1, frames_per_period=48)

plots.style()
fig, axes = plt.subplots(1, 3, figsize=(11.0, 3.3), layout="constrained")
span = np.abs(full.rho - 1).max()
for ax, fr, name in ((axes[0], full, "full model"), (axes[1], weak, "first order")):
    mesh = ax.pcolormesh(fr.t / fr.period, fr.y, fr.rho.T, cmap="RdBu_r", vmin=1 - span,
                         vmax=1 + span, shading="gouraud", rasterized=True)
    ax.set(xlabel=r"$t/T$", ylabel=r"$y$", title=rf"{name}: $\rho/\tilde\rho$")
fig.colorbar(mesh, ax=axes[:2], label=r"$\rho/\tilde\rho$")
axes[2].plot(full.t / full.period, full.V, label=rf"full, $\langle V\rangle = {full.mean_V:.4f}$")
axes[2].plot(weak.t / weak.period, weak.V, "--",
             label=rf"first order, $\varepsilon^2 P_2 = {weak.mean_V:.4f}$")
axes[2].set(xlabel=r"$t/T$", ylabel=r"$V(t)$", title=rf"edge velocity, $\varepsilon = {eps}$")
axes[2].legend(fontsize=8)
plots.panel_labels(axes)
output_dir().mkdir(parents=True, exist_ok=True)
fig.savefig(output_dir() / f"{Path(__file__).stem}.png", dpi=110)
plt.close(fig)
