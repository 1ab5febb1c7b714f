"""How often a local interior-point method, like the paper's, finds the certified optimum.

For the 8-coefficient ansatz (eq. (48)) at C2 = 1/2, amplitude <= 1, omega = 4 pi^2, on
lambda = 0 and 19 log-spaced values from 1e-3 to 1e6: scipy ``trust-constr`` from 8 random
starts per lambda (:func:`_local.optimize_local`, exact gradients and Hessians of
the quadratic forms), each run classified against the certified optimum
(:func:`gaitsearch.optimization.certified.optimize`) as

* ``hit``: feasible (constraint violation <= 1e-6) and P2 within 1e-5 of the optimum;
* ``stopped``: iteration limit reached, or infeasible at the end;
* ``inside the bound``: scipy reports convergence (status 1 or 2) at a feasible point that is
  lower, with the amplitude more than 1e-6 inside a bound that the certified optimum uses in
  full: the barrier stalled before the bound became active (not a different local maximum);
* ``other maximum``: any other converged, feasible, lower point.

Writes ``OUT/local_vs_certified.csv`` (per run), ``OUT/local_vs_certified_summary.csv`` (per
lambda) and ``OUT/local_vs_certified.png``.  Run:
``python experiments/paper_local_vs_certified.py [n_starts]``.
"""
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

import gaitsearch as gs  # noqa: E402
import _scans as pf  # noqa: E402
from gaitsearch.optimization.certified import optimize  # noqa: E402
from _local import optimize_local  # noqa: E402
from gaitsearch import plots  # noqa: E402
from gaitsearch.provenance import output_dir, stamp  # noqa: E402

OUT = output_dir()
SEED = 20240601


def main(n_starts=8):
    basis = gs.Basis()
    lams = np.concatenate([[0.0], pf.lam_grid(n=19)])
    runs, per_lam = [], []
    for lam in lams:
        g = optimize(basis, lam)
        df = optimize_local(basis, lam, n_starts=n_starts, seed=SEED, reference=g)
        converged = df.status.isin([1, 2]) & df.feasible
        inside = converged & g.amplitude_active & (df.amplitude < 1 - 1e-6)
        df["outcome"] = np.select([df.hit, ~converged, inside],
                                  ["hit", "stopped", "inside the bound"], "other maximum")
        df["P2_certified"] = g.P2
        df["relative_deficit"] = (g.P2 - df.P2) / g.P2
        df.insert(0, "lam", lam)
        runs.append(df)
        feas = df[df.feasible]
        per_lam.append(dict(
            lam=lam, P2_certified=g.P2, upper_bound=g.upper_bound,
            best_local=float(feas.P2.max()) if len(feas) else np.nan,
            hits=int(df.hit.sum()), stopped=int((df.outcome == "stopped").sum()),
            inside_bound=int((df.outcome == "inside the bound").sum()),
            other_maximum=int((df.outcome == "other maximum").sum()), n_starts=n_starts,
            median_nit=float(df.nit.median()), seconds=float(df.seconds.sum()),
            worst_feasible_deficit=float(feas.relative_deficit.max()) if len(feas) else np.nan))
    runs = pd.concat(runs, ignore_index=True)
    summary = pd.DataFrame(per_lam)
    OUT.mkdir(parents=True, exist_ok=True)
    params = dict(basis=basis.to_dict(), cost=0.5, amplitude=1.0, n_starts=n_starts,
                  lams="0 and logspace(-3, 6, 19)", hit_rtol=1e-5)
    stamp(runs, OUT / "local_vs_certified.csv", script=__file__, params=params, seeds=SEED)
    stamp(summary, OUT / "local_vs_certified_summary.csv", script=__file__, params=params,
          seeds=SEED)

    plots.style()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.4, 5.2), sharex=True)
    x = np.where(summary.lam > 0, summary.lam, 3e-4)            # lambda = 0 drawn at the left
    a1.semilogx(x, summary.hits / n_starts, "ko-", ms=4, label="hit the certified optimum")
    a1.semilogx(x, summary.stopped / n_starts, "s--", color="tab:red", ms=3,
                label="stopped (iteration limit / infeasible)")
    a1.semilogx(x, summary.inside_bound / n_starts, "^:", color="tab:blue", ms=3,
                label="converged inside the amplitude bound")
    a1.semilogx(x, summary.other_maximum / n_starts, "v-.", color="tab:green", ms=3,
                label="another local maximum")
    a1.set_ylabel(f"fraction of {n_starts} starts")
    a1.set_ylim(-0.05, 1.05)
    a1.legend(fontsize=7, frameon=False, loc="center", bbox_to_anchor=(0.55, 0.5))
    a1.set_title(r"a local method (scipy trust-constr) from random starts against the "
                 r"certified optimum $P_2^*$")
    d = runs[runs.feasible]
    xd = np.where(d.lam > 0, d.lam, 3e-4)
    a2.loglog(xd, np.maximum(d.relative_deficit, 1e-16), ".", color="0.3", ms=4,
              label=r"one run (floor $10^{-16}$)")
    a2.axhline(1e-5, ls=":", color="tab:red", lw=1, label=r"hit threshold $10^{-5}$")
    a2.legend(fontsize=7, frameon=False)
    a2.set_ylabel(r"$(P_2^* - P_2)/P_2^*$, feasible runs")
    a2.set_xlabel(r"turnover $\lambda$ ($\lambda = 0$ drawn at the left edge)")
    fig.tight_layout()
    fig.savefig(OUT / "local_vs_certified.png", dpi=150)
    plt.close(fig)
    total = summary.hits.sum()
    with pd.option_context("display.float_format", "{:.6g}".format, "display.width", 140):
        print(summary.to_string(index=False))
    print(f"hits: {total} of {n_starts * len(lams)} runs "
          f"({total / (n_starts * len(lams)):.1%}); stopped: {summary.stopped.sum()}; "
          f"inside the bound: {summary.inside_bound.sum()}; "
          f"another local maximum: {summary.other_maximum.sum()}")
    print(f"wrote {OUT / 'local_vs_certified.csv'}, ..._summary.csv, "
          f"{OUT / 'local_vs_certified.png'}")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:2]))
