"""How fast each search strategy closes the gap to the certified optimum.

For the paper's 8-coefficient ansatz ``Basis()``, a 32-coefficient basis ``Basis(L=4, K=1)`` and
a 96-coefficient basis ``Basis(L=6, K=2)`` (omega = 4 pi^2, no uniform mode), at a few lambda,
runs ``gs.random_search`` with each strategy ("blind", "cem", "ascent") at a ladder of budgets
(``n_samples`` = number of control evaluations) and several seeds, and records the relative gap
to the certified optimum of the same basis (``gs.optimize``),

    gap = (P2* - best P2 found) / P2*.

Every budget is a separate run with the same seed (the strategies' schedules depend on the
budget: "ascent" spends a tenth of it, at most 2048, on blind starts; "cem" sizes its population
from it), so each point is what a user calling ``random_search(..., n_samples=N)`` gets; all
strategies of one seed start from the same first blind draw.  The runs are independent tasks,
two at a time on two worker processes; the table does not depend on the number of workers.

Second, the claim of the issue for the default strategy: on the ansatz it comes within 1% of the
certified optimum in 10,000 evaluations at every lambda of a 25-point log grid 1e-2..1e5 and at
lambda = 0 (the boundary case where the feasible set is its own boundary).

Writes ``OUT/study_convergence.csv`` (one row per basis, lambda, strategy, budget, seed),
``OUT/study_convergence_summary.csv`` (median gap per strategy and the winner, per basis, lambda
and budget), ``OUT/study_convergence_lambda_grid.csv`` (the default strategy at 10,000
evaluations over the lambda grid) and ``OUT/study_convergence.png`` (log-log gap curves, one
panel per basis, and blind sampling's gap against the dimension).

Resolution (``GAITSEARCH_RESOLUTION``): ``full``: budgets 100..30,000, lambda in {0.1, 10, 1e3,
1e5}, 3 seeds (2 for the costly "ascent" at 30,000), the 25-point grid plus 0; ``quick``: budgets
100..3,000, lambda in {0.1, 1e3}, 1 seed, the check at lambda in {0, 1e-2, 10, 1e5}.
Run: ``python experiments/study_convergence.py``.
"""
from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

import gaitsearch as gs  # noqa: E402
import _references as refs  # noqa: E402
from _resolution import resolution  # noqa: E402
from gaitsearch.search.feasible import AMPLITUDE_TOL  # noqa: E402
from gaitsearch.optimization.certified import optimize  # noqa: E402
from gaitsearch import plots  # noqa: E402
from gaitsearch.provenance import output_dir, stamp  # noqa: E402
from gaitsearch.search.driver import STRATEGIES, random_search  # noqa: E402

OUT = output_dir()
SEED = 20261214
BASES = {"ansatz": (1, 1), "L4K1": (4, 1), "L6K2": (6, 2)}
GRID_BUDGET = 10_000          # the claim: within 1% in 10,000 evaluations
GRID_THRESHOLD = 0.01
BOUND_ATOL = 1e-12            # search P2 above the certificate's dual bound, forms path
WORKERS = 2


def settings(level: str) -> dict:
    """Budgets, lambdas, seeds and the lambda grid of the check, per resolution."""
    if level == "full":
        return dict(budgets=[100, 300, 1_000, 3_000, 10_000, 30_000], lams=[0.1, 10.0, 1e3, 1e5],
                    n_seeds=3, ascent_seeds_at_max=2, bases=list(BASES),
                    grid_lams=[0.0] + np.logspace(-2, 5, 25).tolist())
    return dict(budgets=[100, 300, 1_000, 3_000], lams=[0.1, 1e3], n_seeds=1,
                ascent_seeds_at_max=1, bases=list(BASES), grid_lams=[0.0, 1e-2, 10.0, 1e5])


def task_seed(basis_index: int, lam_index: int, seed_index: int) -> int:
    """The search seed of one (basis, lambda, repeat): shared by every strategy and budget."""
    return int(np.random.SeedSequence([SEED, basis_index, lam_index, seed_index])
               .generate_state(1)[0])


def run_search(task: dict) -> dict:
    """One ``random_search`` (a task for a worker process): the best P2 and what it cost."""
    L, K = BASES[task["basis"]]
    basis = gs.Basis(L=L, K=K)
    t0 = time.perf_counter()
    table = random_search(basis, task["lam"], task["budget"], seed=task["seed"],
                          strategy=task["strategy"])
    seconds = time.perf_counter() - t0
    best = table.iloc[0]
    return dict(task, size=basis.size, P2_best=float(best.P2), C2_best=float(best.C2),
                amplitude_best=float(best.amplitude), n_evaluations=table.attrs["n_evaluations"],
                acceptance_rate=table.attrs["acceptance_rate"],
                feasible_map=table.attrs["feasible_map"],
                recheck_max_error=table.attrs.get("recheck_max_error", np.nan), seconds=seconds)


def run_tasks(tasks, workers=WORKERS):
    """Run tasks (longest first, for the balance of the pool); results in task order."""
    order = sorted(range(len(tasks)), key=lambda i: -tasks[i]["budget"]
                   * (4.0 if tasks[i]["strategy"] in (None, "ascent") else 1.0))
    if workers <= 1:
        results = {i: run_search(tasks[i]) for i in order}
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            done = pool.map(run_search, [tasks[i] for i in order], chunksize=1)
            results = dict(zip(order, done))
    return [results[i] for i in range(len(tasks))]


def certificates(pairs):
    """Certified optimum of each (basis name, lambda): P2*, dual bound and multipliers."""
    out = {}
    for name, lam in pairs:
        L, K = BASES[name]
        g = optimize(gs.Basis(L=L, K=K), lam)
        out[(name, lam)] = dict(P2_opt=g.P2, upper_bound=g.upper_bound, mu=g.mu, nu=g.nu)
    return out


def with_gaps(rows, certs) -> pd.DataFrame:
    """Gap to the optimum, and the excess of the best P2 over two dual bounds.

    ``excess_over_bound`` is against the certificate's bound at amplitude 1.  The search keeps
    candidates with amplitude <= 1 + 1e-10 (``gaitsearch.search.feasible.AMPLITUDE_TOL``), so it may
    legitimately exceed that bound by up to ``nu * 1e-10``; ``excess_over_own_bound`` is
    against ``mu C2 + nu amplitude`` at the candidate's own cost and amplitude, a valid bound
    for any control (``P - mu C - nu A`` is negative semidefinite), so only round-off is left.
    """
    table = pd.DataFrame(rows)
    for key in ("P2_opt", "upper_bound", "mu", "nu"):
        table[key] = [certs[(b, lam)][key] for b, lam in zip(table.basis, table.lam)]
    table["gap"] = (table.P2_opt - table.P2_best) / table.P2_opt
    table["excess_over_bound"] = table.P2_best - table.upper_bound
    table["excess_over_own_bound"] = table.P2_best - (table.mu * table.C2_best
                                                      + table.nu * table.amplitude_best)
    return table


def check_bound(table: pd.DataFrame, atol=BOUND_ATOL):
    """The forms path is exact to round-off: the best P2 never beats the dual bound at its own
    constraint values by more than ``atol``, nor the certificate by more than the amplitude
    tolerance allows (``nu * AMPLITUDE_TOL``) plus ``atol``."""
    slack = table.nu * AMPLITUDE_TOL * table.amplitude_best
    bad = table[(table.excess_over_own_bound > atol) | (table.excess_over_bound > slack + atol)]
    assert bad.empty, f"search above the dual bound:\n{bad.to_string()}"


def convergence_table(cfg: dict, workers=WORKERS) -> pd.DataFrame:
    """One row per (basis, lambda, strategy, budget, seed) with the gap to the optimum."""
    tasks = []
    top = max(cfg["budgets"])
    for bi, name in enumerate(cfg["bases"]):
        for li, lam in enumerate(cfg["lams"]):
            for si in range(cfg["n_seeds"]):
                seed = task_seed(bi, li, si)
                for strategy in STRATEGIES:
                    for budget in cfg["budgets"]:
                        if (strategy == "ascent" and budget == top
                                and si >= cfg["ascent_seeds_at_max"]):
                            continue
                        tasks.append(dict(basis=name, lam=float(lam), strategy=strategy,
                                          budget=int(budget), seed=seed, seed_index=si))
    rows = run_tasks(tasks, workers)
    certs = certificates({(t["basis"], t["lam"]) for t in tasks})
    return with_gaps(rows, certs)


def lambda_grid_check(cfg: dict, workers=WORKERS) -> pd.DataFrame:
    """The default strategy on the ansatz at GRID_BUDGET evaluations over the lambda grid."""
    tasks = [dict(basis="ansatz", lam=float(lam), strategy=None, budget=GRID_BUDGET,
                  seed=task_seed(99, li, 0), seed_index=0)
             for li, lam in enumerate(cfg["grid_lams"])]
    rows = run_tasks(tasks, workers)
    certs = certificates({("ansatz", t["lam"]) for t in tasks})
    table = with_gaps(rows, certs)
    table["strategy"] = "default (" + gs.search.DEFAULT_STRATEGY + ")"
    table["within_1pct"] = table.gap <= GRID_THRESHOLD
    return table


def summarise(table: pd.DataFrame) -> pd.DataFrame:
    """Median gap over seeds per strategy, and the winner, per basis, lambda and budget."""
    med = (table.groupby(["basis", "size", "lam", "budget", "strategy"]).gap.median()
           .unstack("strategy"))
    med.columns = [f"gap_{c}" for c in med.columns]
    cols = [f"gap_{s}" for s in STRATEGIES if f"gap_{s}" in med.columns]
    # ties (all at round-off) go to the cheaper strategy, in STRATEGIES order
    med["winner"] = [STRATEGIES[int(np.argmin(np.maximum(r, 1e-14)))]
                     for r in med[cols].to_numpy()]
    return med.reset_index().sort_values(["size", "lam", "budget"], kind="stable",
                                         ignore_index=True)


def print_summary(summary: pd.DataFrame, grid: pd.DataFrame):
    short = {"blind": "B", "cem": "C", "ascent": "A"}
    print("median gap (P2* - best)/P2* and the winner (B blind, C cem, A ascent):")
    for (name, lam), grp in summary.groupby(["basis", "lam"], sort=False):
        cells = "  ".join(f"{int(r.budget):>6d}:{short[r.winner]} "
                          f"{getattr(r, 'gap_' + r.winner):.1e}"
                          for r in grp.itertuples())
        print(f"  {name:6s} (n={int(grp['size'].iloc[0]):3d}) lam={lam:<8g} {cells}")
    top = summary.budget.max()
    wins = summary.winner.value_counts().to_dict()
    print(f"winners over {len(summary)} (basis, lambda, budget) cells: {wins}")
    last = summary[summary.budget == top]
    print(f"median gaps at {top} evaluations:")
    for r in last.itertuples():
        print(f"  {r.basis:6s} lam={r.lam:<8g} blind {r.gap_blind:.2e}  cem {r.gap_cem:.2e}  "
              f"ascent {r.gap_ascent:.2e}")
    blind = last.pivot(index="lam", columns="size", values="gap_blind")
    print(f"blind sampling's median gap at {top} evaluations, by dimension (columns):")
    print(blind.to_string(float_format=lambda v: f"{v:.3g}"))
    worst = grid.loc[grid.gap.idxmax()]
    print(f"default strategy on the ansatz, {GRID_BUDGET} evaluations, {len(grid)} lambdas "
          f"(0 and {grid.lam[grid.lam > 0].min():g}..{grid.lam.max():g}): worst gap "
          f"{worst.gap:.2e} at lam = {worst.lam:g}; within 1% everywhere: "
          f"{bool(grid.within_1pct.all())}")


def figure(table: pd.DataFrame, path):
    from matplotlib.lines import Line2D

    colors = {"blind": "tab:red", "cem": "tab:blue", "ascent": "tab:green"}
    lams = sorted(table.lam.unique())
    styles = dict(zip(lams, ["-", "--", "-.", ":", (0, (5, 1))]))
    names = list(dict.fromkeys(table.basis))
    plots.style()
    fig, axes = plt.subplots(1, len(names) + 1, figsize=(4.2 * (len(names) + 1), 4.4),
                             layout="constrained")
    floor = 1e-16
    for ax, name in zip(axes, names):
        sub = table[table.basis == name]
        for (strategy, lam), grp in sub.groupby(["strategy", "lam"]):
            g = grp.groupby("budget").gap
            med = np.maximum(g.median(), floor)
            ax.loglog(med.index, med.values, color=colors[strategy], ls=styles[lam], lw=1.3,
                      marker=".")
            lo, hi = np.maximum(g.min(), floor), np.maximum(g.max(), floor)
            ax.fill_between(med.index, lo.values, hi.values, color=colors[strategy], alpha=0.08)
        ax.axhline(GRID_THRESHOLD, color="k", lw=0.6, ls=":")
        ax.set(xlabel=r"evaluations $N$ (n_samples)",
               ylabel=r"$(P_2^* - P_2^{\mathrm{best}})/P_2^*$ (median and range over seeds)",
               title=f"{refs.basis_label(name)}: {int(sub['size'].iloc[0])} coefficients",
               ylim=(floor / 2, 2))
        ax.text(0.98, 0.03, r"$10^{-16}$: round-off", transform=ax.transAxes, ha="right",
                fontsize=7, color="0.4")
        ax.grid(True, which="major", lw=0.3)
    ax = axes[-1]
    top = table.budget.max()
    blind = table[(table.strategy == "blind") & (table.budget == top)]
    sizes = sorted(blind["size"].unique())
    for lam, grp in blind.groupby("lam"):
        m = grp.groupby("size").gap.median()
        ax.loglog(m.index, m.values, marker="o", ls=styles[lam], color="tab:red")
    ax.set(xlabel="coefficients", ylabel=r"$(P_2^* - P_2^{\mathrm{best}})/P_2^*$ (median)",
           title=rf"blind sampling's best after $N = {top:,}$".replace(",", r"\,"))
    ax.set_xticks(sizes, [str(s) for s in sizes])
    ax.grid(True, which="major", lw=0.3)
    handles = [Line2D([], [], color=c, lw=2, label=refs.STRATEGY_LABELS[s]) for s, c in colors.items()]
    handles += [Line2D([], [], color="k", ls=styles[lam],
                       label=rf"$\lambda = {plots.tex_number(lam)}$") for lam in lams]
    handles += [Line2D([], [], color="k", ls=":", lw=0.6, label="1% gap")]
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8,
               frameon=False)
    plots.panel_labels(axes)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main():
    level = resolution()
    cfg = settings(level)
    t0 = time.perf_counter()
    table = convergence_table(cfg)
    grid = lambda_grid_check(cfg)
    summary = summarise(table)
    OUT.mkdir(parents=True, exist_ok=True)
    params = dict(level=level, **cfg, bases_LK=BASES, omega=gs.OMEGA_PAPER, cost=0.5,
                  amplitude=1.0, path="forms", solver="spectral", workers=WORKERS,
                  grid_budget=GRID_BUDGET, gap="(P2_opt - P2_best)/P2_opt")
    seeds = dict(root=SEED, rule="SeedSequence([root, basis_index, lam_index, seed_index])"
                 ".generate_state(1)[0]; grid check: basis_index 99")
    stamp(table, OUT / "study_convergence.csv", script=__file__, params=params, seeds=seeds)
    stamp(summary, OUT / "study_convergence_summary.csv", script=__file__, params=params,
          seeds=seeds)
    stamp(grid, OUT / "study_convergence_lambda_grid.csv", script=__file__, params=params,
          seeds=seeds)
    figure(table, OUT / "study_convergence.png")
    print_summary(summary, grid)
    both = pd.concat([table, grid])
    print(f"largest excess of a search's best P2 over the certificate's bound: "
          f"{both.excess_over_bound.max():.2e} (amplitude tolerance 1e-10 allows nu * 1e-10); "
          f"over the dual bound at its own C2 and amplitude: "
          f"{both.excess_over_own_bound.max():.2e}")
    check_bound(table)
    check_bound(grid)
    print(f"study_convergence ({level}): {len(table) + len(grid)} searches in "
          f"{time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
