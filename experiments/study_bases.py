"""The study: does the ansatz optimum survive in richer control spaces?

For bases of the paper's admissible space (no uniform mode) with L in {1, 2, 4, 8, 16, 32}
(K in {1, 2, 3} for L <= 8, K = 1 above) at omega = 4 pi^2, on a log grid of lambda from 1e-2 to
1e5, computes the certified optimum (``gs.optimize``) and the best gait found by the default
search strategy (``gs.random_search``, 10,000 evaluations through the quadratic forms), with
their costs, theta and travelling fractions.

Writes ``OUT/study_bases.csv`` (one row per basis and lambda), ``OUT/study_bases_summary.csv``
(L-convergence at fixed lambda, gain over the ansatz, dip and transition per basis) and
``OUT/study_bases.png``.  Resolution (``GAITSEARCH_RESOLUTION``): ``full`` is the grid above
(25 lambdas); ``quick`` uses 7 lambdas, K <= 2 and L <= 16.
Run: ``python experiments/study_bases.py``.
"""
import json
import os
from concurrent.futures import ProcessPoolExecutor

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

import gaitsearch as gs  # noqa: E402
import _scans as pf  # noqa: E402
from _resolution import resolution  # noqa: E402
from gaitsearch.optimization.certified import optimize  # noqa: E402
from gaitsearch import plots  # noqa: E402
from gaitsearch.provenance import output_dir, stamp  # noqa: E402
from gaitsearch.search.driver import random_search, wave_measures  # noqa: E402

OUT = output_dir()
SEED = 20261213


def bases(level):
    if level == "full":
        return [(L, K) for L in (1, 2, 4, 8) for K in (1, 2, 3)] + [(16, 1), (32, 1)]
    return [(L, K) for L in (1, 2, 4, 8) for K in (1, 2)] + [(16, 1)]


def case(job):
    """Certified optimum and default search for one (L, K, lam, seed)."""
    L, K, lam, seed, n_search = job
    basis = gs.Basis(L=L, K=K)
    g = optimize(basis, lam)
    table = random_search(basis, lam, n_search, seed=seed)
    best = table.iloc[0]
    return dict(
        L=L, K=K, size=basis.size, lam=lam, P2_opt=g.P2, upper_bound=g.upper_bound,
        gap_certificate=g.gap, C2_mech=g.C2_mech, C2_chem=g.C2_chem, amplitude=g.amplitude,
        case=g.case, **wave_measures(g.control), P2_search=best.P2,
        search_gap=(g.P2 - best.P2) / g.P2, search_evaluations=table.attrs["n_evaluations"],
        search_acceptance=table.attrs["acceptance_rate"],
        search_feasible_map=table.attrs["feasible_map"], search_seed=seed,
        search_recheck=table.attrs["recheck_max_error"], search_theta=best.theta,
        search_travelling_s=best.travelling_s, coeffs=json.dumps(g.control.coeffs.tolist()),
        seconds_optimize=g.seconds)


def main(workers=2):
    level = resolution()
    lams = np.logspace(-2, 5, 25 if level == "full" else 7)
    n_search = 5_000 if level == "full" else 2_000
    seeds = np.random.SeedSequence(SEED).generate_state(len(lams) * 64)
    jobs = [(L, K, lam, int(seeds[li * 64 + bi]), n_search)
            for bi, (L, K) in enumerate(bases(level)) for li, lam in enumerate(lams)]
    # one process per core; each case is independent and seeded, so the table does not
    # depend on the number of workers
    with ProcessPoolExecutor(workers, initializer=_one_thread) as ex:
        rows = list(ex.map(case, jobs, chunksize=1))
    table = pd.DataFrame(rows)
    for (L, K), grp in table.groupby(["L", "K"], sort=False):
        print(f"L={L:2d} K={K}: P2* from {grp.P2_opt.iloc[0]:.4f} to {grp.P2_opt.iloc[-1]:.4f}; "
              f"worst search gap {grp.search_gap.max():.2e}")
    # the search never beats the certificate beyond round-off and the amplitude tolerance
    # (candidates may use amplitude 1 + 1e-10, worth at most about 1e-10 relative in P2)
    assert np.all(table.P2_search <= table.upper_bound * (1 + 1e-10) + 1e-12), "above the bound"
    OUT.mkdir(parents=True, exist_ok=True)
    stamp(table, OUT / "study_bases.csv", script=__file__,
          params=dict(level=level, lams=lams.tolist(), bases=bases(level), n_search=n_search,
                      omega=gs.OMEGA_PAPER, cost=0.5, amplitude=1.0), seeds=dict(root=SEED))
    summary = summarise(table)
    stamp(summary, OUT / "study_bases_summary.csv", script=__file__, params=dict(level=level))
    with pd.option_context("display.width", 160, "display.max_rows", 200):
        print(summary.to_string(index=False))
    trans = transitions(table)
    stamp(trans, OUT / "study_bases_transitions.csv", script=__file__, params=dict(level=level))
    print(trans.to_string(index=False))
    figure(table, OUT / "study_bases.png")


def transitions(table):
    """Per K = 1 basis, located precisely from the certified optimum (Brent in log10 lambda,
    :mod:`_scans`): the dip of P2*(lambda) (position, depth below 1/(4 pi)) and
    the lambda where theta falls below 0.01, each bracketed by the study's grid."""
    rows = []
    for L, grp in table[table.K == 1].groupby("L"):
        grp = grp.sort_values("lam").reset_index(drop=True)
        basis = gs.Basis(L=int(L))
        i = int(grp.P2_opt.idxmin())
        lo, hi = grp.lam.iloc[max(i - 1, 0)], grp.lam.iloc[min(i + 1, len(grp) - 1)]
        dip_lam, dip_P2 = pf.log_minimum(basis, "P2", lo, hi)
        below = np.flatnonzero(grp.theta.to_numpy() < 0.01)
        j = int(below[0]) if below.size else None
        theta_lam = (pf.log_crossing(basis, "theta", 0.01, grp.lam.iloc[j - 1], grp.lam.iloc[j])
                     if j else np.nan)
        P0 = gs.limits.P2_slow_turnover
        rows.append(dict(L=int(L), dip_lambda=dip_lam, dip_P2=dip_P2,
                         dip_depth_relative=(P0 - dip_P2) / P0, theta_below_001_lambda=theta_lam))
    return pd.DataFrame(rows)


def _one_thread():
    os.environ["NUMBA_NUM_THREADS"] = "1"


def summarise(table):
    """Per lambda: the ansatz optimum, the best over all bases, the L-sequence at K = 1 and
    whether it has settled to 1% (relative change between the two largest L)."""
    rows = []
    k1 = table[table.K == 1]
    Lmax = k1.L.max()
    Lprev = sorted(k1.L.unique())[-2]
    for lam, grp in table.groupby("lam"):
        ansatz = float(grp[(grp.L == 1) & (grp.K == 1)].P2_opt.iloc[0])
        best = grp.loc[grp.P2_opt.idxmax()]
        g1 = k1[k1.lam == lam].set_index("L").P2_opt
        change = abs(g1[Lmax] - g1[Lprev]) / abs(g1[Lmax])
        rows.append(dict(lam=lam, P2_ansatz=ansatz, P2_best=best.P2_opt, best_L=int(best.L),
                         best_K=int(best.K), gain_over_ansatz=best.P2_opt / ansatz - 1,
                         **{f"P2_L{L}_K1": g1[L] for L in g1.index},
                         L_change_last=change, L_settled_1pct=bool(change < 0.01),
                         theta_best=best.theta, travelling_s_best=best.travelling_s,
                         worst_search_gap=grp.search_gap.max()))
    return pd.DataFrame(rows)


def figure(table, path):
    """(a) the certified optimum per basis on log axes (the dip below 1/(4 pi) and the climb
    to the lambda -> infinity limit; K = 2, 3 dashed with markers over K = 1); (b) the
    travelling fraction of s1; (c) the default search's gap to the certificate."""
    plots.style()
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.6), layout="constrained")
    ax = axes[0]
    markers = {2: "o", 3: "s"}
    for (L, K), grp in table.groupby(["L", "K"]):
        if K == 1:
            ax.loglog(grp.lam, grp.P2_opt, lw=1.4, label=f"$L={L}$, $K=1$", zorder=2)
        elif L == table.L.max() or L == 8:
            ax.loglog(grp.lam, grp.P2_opt, ls="--", lw=0.9, marker=markers.get(K, "^"), ms=4,
                      mfc="none", label=f"$L={L}$, $K={K}$", zorder=3)
    ax.axhline(gs.limits.P2_slow_turnover, color="k", ls=":", lw=0.8)
    ax.axhline(gs.limits.P2_fast_turnover, color="k", ls=":", lw=0.8)
    ax.annotate(r"$1/(4\pi)$", (table.lam[table.lam > 0].min(), gs.limits.P2_slow_turnover),
                xytext=(2, 3), textcoords="offset points", fontsize=8)
    ax.annotate(r"$P_2^\infty$ (ansatz)", (table.lam[table.lam > 0].min(),
                                           gs.limits.P2_fast_turnover),
                xytext=(2, 3), textcoords="offset points", fontsize=8)
    ax.set(xlabel=r"$\lambda$", ylabel=r"certified optimum $P_2^*$",
           title=r"optimum by basis ($\omega = 4\pi^2$)")
    ax.legend(fontsize=7, ncol=2)
    ax = axes[1]
    for L, grp in table[table.K == 1].groupby("L"):
        ax.semilogx(grp.lam, grp.travelling_s, label=f"$L={L}$")
    ax.set(xlabel=r"$\lambda$", ylabel=r"travelling fraction of $s_1$ (optimum)",
           title="travelling (1) to standing (0)")
    ax.legend(fontsize=7)
    ax = axes[2]
    for L, grp in table.groupby("L"):
        ax.loglog(grp.lam, np.maximum(grp.search_gap, 1e-16), ".", label=f"$L={L}$")
    ax.set(xlabel=r"$\lambda$", ylabel=r"$(P_2^* - P_2^{search})/P_2^*$ (floor $10^{-16}$)",
           title="default search against the certificate")
    ax.legend(fontsize=7)
    plots.panel_labels(axes)
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
