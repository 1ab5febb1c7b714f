"""The study, omega optimised: where on 1e-3..1e2 times 4 pi^2 does the best frequency sit?

For the bases ``Basis(L, K=1, omega)`` with L in {1, 2, 4, 8} (quick: {1, 2, 4}) and a log grid of
lambda from 1e-2 to 1e5 (full: 25 values, quick: 5), maximises the certified optimum
``gs.optimize(basis, lam).P2`` over omega in [1e-3, 1e2] x 4 pi^2: a coarse log grid (21 points,
quick 11) and a bounded Brent refinement in log10(omega) around the best grid point.  Records
omega*, P2*(omega*), P2* at omega = 4 pi^2, and where omega* sits: interior, pinned at an end of
the range, or at the feasibility edge (the lowest omega at which C2 = 1/2 is reachable with
amplitude <= 1; at lambda -> 0 that edge is omega = 4 pi^2, docs/paper-notes.md, note 1). Harmonics
k > 1 of a K > 1 basis are frequencies k omega, so K = 1 with free omega already spans the
single-harmonic gaits.

Writes ``OUT/study_omega.csv`` and ``OUT/study_omega.png``.
Run: ``python experiments/study_omega.py``.
"""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import scipy.optimize as so  # noqa: E402

import gaitsearch as gs  # noqa: E402
from _resolution import resolution  # noqa: E402
from gaitsearch.optimization.certified import Infeasible  # noqa: E402
from gaitsearch import plots  # noqa: E402
from gaitsearch.provenance import output_dir, stamp  # noqa: E402

OUT = output_dir()
LOG_RANGE = (-3.0, 2.0)          # log10(omega / (4 pi^2))
INFEASIBLE = -1.0


def optimum_at(L, lam, z):
    """Certified optimum at omega = 4 pi^2 10**z; -1 where C2 = 1/2 is out of reach (at small
    omega and lambda the cost per amplitude, ~ Omega^2/(Omega^2 + q^4), is too small).  A
    feasible optimum is >= 0 (the mirror of a gait reverses P2), so -1 marks infeasibility."""
    try:
        return gs.optimize(gs.Basis(L=L, K=1, omega=gs.OMEGA_PAPER * 10**z), lam).P2
    except Infeasible:
        return INFEASIBLE


def best_omega(L, lam, n_grid):
    """(log10 omega*/(4 pi^2), P2*) maximising the certified optimum over omega."""
    f = lambda z: optimum_at(L, lam, z)  # noqa: E731
    zs = np.linspace(*LOG_RANGE, n_grid)
    vals = np.array([f(z) for z in zs])
    i = int(vals.argmax())
    lo, hi = zs[max(i - 1, 0)], zs[min(i + 1, n_grid - 1)]
    res = so.minimize_scalar(lambda z: -f(z), bounds=(lo, hi), method="bounded",
                             options=dict(xatol=1e-4))
    z, P = (res.x, -res.fun) if -res.fun >= vals[i] else (zs[i], vals[i])
    return float(z), float(P), zs, vals


def main():
    level = resolution()
    Ls = (1, 2, 4, 8) if level == "full" else (1, 2, 4)
    lams = np.logspace(-2, 5, 25 if level == "full" else 5)
    n_grid = 21 if level == "full" else 11
    rows, curves = [], {}
    for L in Ls:
        for lam in lams:
            z, P, zs, vals = best_omega(L, lam, n_grid)
            at_paper = gs.optimize(gs.Basis(L=L, K=1), lam).P2
            below = vals[zs < z - 1e-9]
            edge = ("low end" if z <= LOG_RANGE[0] + 1e-3 else
                    "high end" if z >= LOG_RANGE[1] - 1e-3 else
                    "feasibility edge" if below.size and below[-1] == INFEASIBLE else "interior")
            feasible = zs[vals > INFEASIBLE]
            rows.append(dict(L=L, lam=lam, omega_over_4pi2=10**z, log10_omega_over_4pi2=z,
                             P2_best_omega=P, P2_at_4pi2=at_paper, gain=P / at_paper - 1,
                             where=edge, lowest_feasible_omega_over_4pi2=10 ** feasible.min()))
            curves[(L, lam)] = (zs, vals)
        print(f"L={L}: omega*/(4 pi^2) from {rows[-len(lams)]['omega_over_4pi2']:.3g} to "
              f"{rows[-1]['omega_over_4pi2']:.3g}", flush=True)
    table = pd.DataFrame(rows)
    OUT.mkdir(parents=True, exist_ok=True)
    stamp(table, OUT / "study_omega.csv", script=__file__,
          params=dict(level=level, Ls=Ls, lams=lams.tolist(), log_range=LOG_RANGE, n_grid=n_grid))
    with pd.option_context("display.width", 160, "display.max_rows", 200):
        print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    plots.style()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), layout="constrained")
    for L, grp in table.groupby("L"):
        axes[0].loglog(grp.lam, grp.omega_over_4pi2, "o-", ms=3, label=rf"$L = {L}$")
        axes[1].semilogx(grp.lam, grp.gain, "o-", ms=3, label=rf"$L = {L}$")
    axes[0].axhspan(10**LOG_RANGE[0], 10**LOG_RANGE[1], color="0.95", zorder=0,
                    label=r"searched: $10^{-3} \ldots 10^{2} \times 4\pi^2$")
    axes[0].axhline(1.0, color="0.4", ls="--", lw=0.9, label=r"the paper's $\omega = 4\pi^2$")
    axes[0].set(xlabel=r"$\lambda$", ylabel=r"$\omega^* / (4\pi^2)$",
                title=r"the best frequency ($K = 1$; at the range's low end: $\omega \to 0$)")
    axes[1].axhline(0.0, color="0.4", ls="--", lw=0.9, label=r"no gain ($\omega^* = 4\pi^2$)")
    axes[1].set(xlabel=r"$\lambda$", ylabel=r"$P_2^*(\omega^*) / P_2^*(4\pi^2) - 1$",
                title=r"the gain from optimising $\omega$")
    for ax in axes:
        ax.legend(fontsize=8)
    plots.panel_labels(axes)
    fig.savefig(OUT / "study_omega.png", dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
