r"""Random search against the certified optimum

Random searches over the Fourier basis $L = 2$ (two spatial modes, one harmonic; 16
coefficients) at $\lambda = 100$, on the cost sphere $C_2 = 1/2$: the best $P_2$ found against
the number of samples, for blind sampling and for the package's default strategy, beside the
certified optimum of that basis (`gs.optimize`) and the continuum optimum over every admissible
control. Blind sampling creeps towards the certificate, the default strategy (local ascent
from random starts) reaches it; neither passes it. The basis itself stays well below the
continuum optimum, whose edge layers no two Fourier modes resolve.
"""
import os
from pathlib import Path

import matplotlib.pyplot as plt

import gaitsearch as gs
from gaitsearch import plots
from gaitsearch.provenance import output_dir

QUICK = os.environ.get("GAITSEARCH_RESOLUTION") == "quick"
lam, basis = 100.0, gs.Basis(L=2)
counts = [100] if QUICK else [100, 300, 1_000, 3_000, 10_000, 30_000]
best = gs.optimize(basis, lam)
cont = gs.continuum_optimum(lam)

plots.style()
fig, ax = plt.subplots(figsize=(6.4, 3.6), layout="constrained")
for strategy, label, style in (("blind", "blind sampling", "o-"), (None, "default strategy", "s-")):
    found = [gs.random_search(basis, lam, n_samples=n, seed=1, strategy=strategy).P2.max()
             for n in counts]
    assert max(found) <= best.upper_bound + 1e-9            # no search beats the certificate
    ax.plot(counts, found, style, ms=4, label=label)
ax.axhline(best.P2, color="C2", lw=2, label=rf"certified optimum, $L = 2$: {best.P2:.4f}")
ax.axhline(cont.P2, color="C3", lw=2, ls="--", label=rf"continuum $P_2^*$: {cont.P2:.4f}")
ax.set(xscale="log", xlabel="control evaluations", ylabel=r"best $P_2$ found",
       title=rf"random search at $\lambda = {lam:g}$")
ax.legend(fontsize=8, loc="center right")
output_dir().mkdir(parents=True, exist_ok=True)
fig.savefig(output_dir() / f"{Path(__file__).stem}.png", dpi=110)
plt.close(fig)
