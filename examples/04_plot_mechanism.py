r"""Which field carries the gain

The cost of the continuum optimum split into its mechanical part
$\langle \partial_y w_1\, \partial_y s_1\rangle$ and chemical part
$\lambda \langle u_1 (s_1 + u_1 - w_1)\rangle$ (eq. (23)), and its performance split into what
$s_1$ alone, $u_1$ alone and their interplay give (the optimum's $u_1$ or $s_1$ set to zero),
from `data/continuum.csv`. At slow turnover the mechanics does everything. At fast turnover the
chemical part of the cost exceeds the whole budget while the mechanical part turns negative
(the active stress gives work back); $u_1$ alone carries most of the gain, the interplay of the
two fields the rest, and $s_1$ alone nothing.
"""
from pathlib import Path

import matplotlib.pyplot as plt
import pandas as pd

from gaitsearch import plots
from gaitsearch.provenance import output_dir

DATA = Path(__file__).resolve().parents[1] / "data"
df = pd.read_csv(DATA / "continuum.csv")
df = df[(df.status == "converged") & (df.lam > 0)]

plots.style()
fig, axes = plt.subplots(1, 2, figsize=(8.5, 3.3), layout="constrained")
axes[0].plot(df.lam, df.C2_mech, "o-", ms=3, label=r"$C_{2,\mathrm{mech}}$")
axes[0].plot(df.lam, df.C2_chem, "s-", ms=3, label=r"$C_{2,\mathrm{chem}}$")
axes[0].axhline(0.5, color="0.7", lw=0.8)
axes[0].set(xscale="log", xlabel=r"$\lambda$", ylabel="cost", title=r"cost split, $C_2 = 1/2$")
for column, label in (("P2_s_only", r"$s_1$ alone"), ("P2_u_only", r"$u_1$ alone"),
                      ("P2_cross", "interplay")):
    axes[1].plot(df.lam, df[column] / df.P2, "o-", ms=3, label=label)
axes[1].set(xscale="log", xlabel=r"$\lambda$", ylabel=r"fraction of $P_2^*$",
            title="performance split")
for ax in axes:
    ax.legend(fontsize=8)
plots.panel_labels(axes)
output_dir().mkdir(parents=True, exist_ok=True)
fig.savefig(output_dir() / f"{Path(__file__).stem}.png", dpi=110)
plt.close(fig)
