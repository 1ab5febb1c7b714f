"""Space-time maps and travelling measures of the best gaits of richer bases.

For the certified optima of ``Basis(L=1)`` (the paper's ansatz), ``Basis(L=8, K=1)`` and
``Basis(L=4, K=3)`` at lambda in {0.1, 30, 1e3, 1e5}, records the travelling measures of s1 and
u1 (theta of the dominant block, energy-weighted theta, travelling fractions, signed direction)
and how the energy of s1 and u1 is spread over spatial modes l; plots s1, u1 and the density
variation w1 - s1 over one period for the L = 8 optima (the paper's Fig. TWtoSWtransition (b)
for a richer basis).

Writes ``OUT/study_maps.csv`` and ``OUT/study_maps.png``.  Run: ``python experiments/study_maps.py``.
"""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

import gaitsearch as gs  # noqa: E402
from gaitsearch.controls import waves  # noqa: E402
from gaitsearch import plots  # noqa: E402
from gaitsearch.provenance import output_dir, stamp  # noqa: E402
from gaitsearch.search.driver import wave_measures  # noqa: E402

OUT = output_dir()
LAMS = (0.1, 30.0, 1e3, 1e5)
BASES = ((1, 1), (8, 1), (4, 3))


def mode_spread(ctrl, field):
    """Energy-weighted mean spatial mode l of a field and the share of its energy in l = 1."""
    pro, retro = waves.block_energies(ctrl, field)
    e = (pro + retro).sum(axis=0)
    if e.sum() == 0:
        return np.nan, np.nan
    ls = np.arange(e.size)
    return float((ls * e).sum() / e.sum()), float(e[1] / e.sum())


def main():
    rows, maps = [], {}
    for L, K in BASES:
        basis = gs.Basis(L=L, K=K)
        for lam in LAMS:
            g = gs.optimize(basis, lam)
            ctrl = g.control
            mean_l_s, share1_s = mode_spread(ctrl, "s")
            mean_l_u, share1_u = mode_spread(ctrl, "u")
            rows.append(dict(L=L, K=K, lam=lam, P2=g.P2, C2_mech=g.C2_mech, C2_chem=g.C2_chem,
                             **wave_measures(ctrl),
                             direction_s=waves.travelling_fraction(ctrl, "s", signed=True),
                             mean_l_s=mean_l_s, share_l1_s=share1_s, mean_l_u=mean_l_u,
                             share_l1_u=share1_u))
            if (L, K) == (8, 1):
                ev = gs.evaluate(ctrl, lam)
                t, y, w1 = ev.w1(64, 128)
                s1, u1 = ctrl.sample(64, 128)
                maps[lam] = (t, y, s1, u1, w1 - s1)
    table = pd.DataFrame(rows)
    OUT.mkdir(parents=True, exist_ok=True)
    stamp(table, OUT / "study_maps.csv", script=__file__,
          params=dict(lams=LAMS, bases=BASES, omega=gs.OMEGA_PAPER))
    with pd.option_context("display.width", 200, "display.max_rows", 100):
        print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    plots.style()
    fig, axes = plt.subplots(3, len(LAMS), figsize=(4.4 * len(LAMS), 9), sharex=True,
                             sharey=True, layout="constrained")
    names = (r"$s_1$", r"$u_1$", r"$w_1 - s_1$")
    for j, lam in enumerate(LAMS):
        t, y, s1, u1, rho1 = maps[lam]
        T = 2 * np.pi / gs.OMEGA_PAPER
        for i, (name, F) in enumerate(zip(names, (s1, u1, rho1))):
            ax = axes[i, j]
            vmax = max(np.abs(F).max(), 1e-300)
            mesh = ax.pcolormesh(t / T, y, F.T, cmap="RdBu_r", vmin=-vmax, vmax=vmax,
                                 shading="auto")
            fig.colorbar(mesh, ax=ax, label=name)
            ax.set_title(rf"{name}, $\lambda = {plots.tex_number(lam)}$")
            if i == 2:
                ax.set_xlabel(r"$t/T$")
            if j == 0:
                ax.set_ylabel(r"$y$")
    fig.suptitle(r"certified optima of $L = 8$, $K = 1$ at $\omega = 4\pi^2$ "
                 "(colour scale per panel)")
    plots.panel_labels(axes.ravel())
    fig.savefig(OUT / "study_maps.png", dpi=100)
    plt.close(fig)


if __name__ == "__main__":
    main()
