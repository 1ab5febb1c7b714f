r"""The travelling wave of slow turnover

At $\lambda = 0$ the optimum is the travelling wave $s_1 = a \sin(\omega t - 2\pi y)$ with
$a = \sqrt 2/(2\pi)$ and $\omega = 4\pi^2$: cost $1/2$, amplitude 1, $P_2 = 1/(4\pi)$. The maps
show the active-stress potential over one period (the wave runs towards $+y$, the direction of
motion) and the wave measures: the travelling fraction and $\theta/(1 - 1/\sqrt 2)$ both 1.
"""
import math
from pathlib import Path

import matplotlib.pyplot as plt

import gaitsearch as gs
from gaitsearch import plots
from gaitsearch.provenance import output_dir

tw = gs.limits.travelling_wave()
ev = gs.evaluate(tw, 0.0)
assert abs(ev.P2 - 1 / (4 * math.pi)) < 1e-12 and abs(ev.C2 - 0.5) < 1e-12

plots.style()
fig, axes = plt.subplots(1, 2, figsize=(8.0, 3.2), layout="constrained")
plots.space_time(tw, field="s", ax=axes[0], periods=2)
axes[0].set_title(rf"$\lambda = 0$: $P_2 = {ev.P2:.5f} = 1/(4\pi)$")
plots.wave_measures(tw, ax=axes[1])
plots.panel_labels(axes)
output_dir().mkdir(parents=True, exist_ok=True)
fig.savefig(output_dir() / f"{Path(__file__).stem}.png", dpi=110)
plt.close(fig)
