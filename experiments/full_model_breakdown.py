"""Where the weak-actuation theory breaks, and whether its optimum survives: the full model.

For the best gaits of the paper's 8-coefficient ansatz (Basis(L=1, K=1)) and of the richest
search basis (Basis(L=4, K=2)), certified optima of :func:`gaitsearch.optimization.certified.optimize`, at
lambda in {0, 1, 10, 100}:

1. **Breakdown sweep.**  ``<V>/eps**2`` of the full model (eqs. (12), (13);
   :mod:`gaitsearch.full_model`) on a geometric eps ladder from 0.1 up to the amplitude where the
   density approaches zero (``min rho/rho_tilde <= 0.05``), where it piles up instead
   (``max rho/rho_tilde >= 20``: at lam > 0 the reaction has no positive equilibrium where
   ``u >= 1``), or where the solver gives up; against the weak-theory P2 (eq. (27), exact
   spectral) and the eps -> 0 limit of the same discretisation (``weak_limit``).
2. **eps_10**: the amplitude at which the second-order prediction ``eps**2 P2`` is off by 10%
   (root of ``|<V>/(eps**2 P2) - 1| = 0.1``, bracketed by the sweep and refined by Brent's
   method), with a resolution check there (the same solve at a hundred times smaller
   tolerance).
3. **Re-ranking.**  The top gaits of :func:`gaitsearch.random_search` in Basis(L=4, K=2), the two
   optima and the closed-form protocols (travelling and standing wave), ranked by P2 and by their
   full-model ``<V>/eps**2`` at eps in {0.5, 1, 2, 4}: is the weak-theory optimum still the best?
   All have C2 = 1/2 and amplitude <= 1 (the closed forms at their own C2), so they are
   compared at equal weak-theory cost; the full-model power C (eq. (18)) is reported too.

Writes ``OUT/full_model_breakdown.csv`` (the sweep), ``OUT/full_model_breakdown_eps10.csv``,
``OUT/full_model_reranking.csv`` and ``OUT/full_model_breakdown.png``.
Run: ``python experiments/full_model_breakdown.py`` (about a minute on two cores);
``--quick`` for a smoke run.
"""
import argparse
import math
import time

import numpy as np
import pandas as pd
from scipy.optimize import brentq
from scipy.stats import kendalltau

import gaitsearch as gs
from gaitsearch import full_model as fm
from gaitsearch import plots
from gaitsearch.provenance import output_dir, stamp

OUT = output_dir()
LAMS = [0.0, 1.0, 10.0, 100.0]
RERANK_LAMS = [0.0, 10.0, 100.0]
RERANK_EPS = [0.5, 1.0, 2.0, 4.0]
TOL = 1e-6               # relative tolerance of every full-model solve
FINE_TOL = 1e-8          # the resolution check at eps_10
FD_NY = 256              # nodes of the FD weak-theory P2 shown for comparison
RHO_LOW, RHO_HIGH = 0.05, 20.0
EPS_MAX = 40.0
PAPER, RICH = gs.Basis(L=1, K=1), gs.Basis(L=4, K=2)


def optimum(basis, lam):
    """The certified optimum of the basis, or None where the problem is infeasible."""
    from gaitsearch.optimization.certified import Infeasible, optimize

    try:
        return optimize(basis, lam).control
    except Infeasible:
        return None


def fd_P2(ctrl, lam, Ny):
    """The FD weak-theory P2 (gaitsearch.fd) on the same Ny, time-converged (Nt = 4096: its
    cost does not depend on Nt for modal controls), or NaN where it is not available."""
    try:
        return gs.evaluate(ctrl, lam, method="fd", grid=(4096, Ny)).P2
    except (NotImplementedError, ImportError, TypeError):
        return float("nan")


def solve(ctrl, lam, eps, tol=TOL, start=None):
    return fm.periodic_state(ctrl, lam, eps, tol=tol, start=start)


def sweep(name, ctrl, lam, P2, eps_ladder):
    """<V>/eps^2 along the ladder until rho approaches zero, piles up, or the solver fails;
    each rung started from the one below.  Returns the rows, why it stopped and the solutions."""
    rows, sols, prev, stop = [], [], None, "eps_max"
    P2_grid = fm.weak_limit(ctrl, lam, tol=TOL)
    for eps in eps_ladder:
        try:
            sol = solve(ctrl, lam, eps, start=prev)
        except fm.DensityCollapseError:
            stop = "collapse (solver)"
            break
        except fm.DensityBlowUpError:
            stop = "blow-up (solver)"
            break
        except fm.FullModelError as exc:
            stop = f"solver: {type(exc).__name__}"
            break
        prev = sol
        sols.append(sol)
        ev = gs.evaluate(ctrl, lam)
        rows.append(dict(lam=lam, gait=name, eps=eps, P2=P2, P2_grid=P2_grid,
                         V_over_eps2=sol.P2_estimate, ratio=sol.P2_estimate / P2,
                         ratio_grid=sol.P2_estimate / P2_grid, C_over_eps2=sol.C2_estimate,
                         C2=ev.C2, rho_min=sol.rho_min, rho_max=sol.rho_max,
                         newton_iterations=sol.iterations, Nt=sol.grid[0], p=sol.mesh.p))
        if sol.rho_min <= RHO_LOW:
            stop = f"rho_min <= {RHO_LOW}"
            break
        if sol.rho_max >= RHO_HIGH:
            stop = f"rho_max >= {RHO_HIGH}"
            break
    return rows, stop, sols


def eps_at_10_percent(name, ctrl, lam, P2, rows, sols):
    """Root of |<V>/(eps^2 P2) - 1| = 0.1 bracketed by the sweep, refined by Brent's method
    (each trial started from the rung below the bracket)."""
    dev = np.array([r["ratio"] - 1 for r in rows])
    dev_grid = np.array([r["ratio_grid"] - 1 for r in rows])
    eps = np.array([r["eps"] for r in rows])
    hit = np.flatnonzero(np.abs(dev) >= 0.1)
    out = dict(lam=lam, gait=name, P2=P2, eps_10=np.nan, side="", ratio_at_eps_10=np.nan,
               grid_check=np.nan, rho_min_at_eps_10=np.nan, rho_max_at_eps_10=np.nan,
               correction_coeff=np.nan, order=np.nan)
    # the leading correction from the small-eps end of the sweep, against the eps -> 0 limit of
    # the same discretisation: ratio_grid - 1 ~ c eps^p
    small = [(e, d) for e, d in zip(eps, dev_grid) if e <= 0.45]
    if len(small) >= 3:
        (e1, d1), (e2, d2) = small[0], small[2]
        out["order"] = math.log(abs(d2 / d1)) / math.log(e2 / e1)
        out["correction_coeff"] = d1 / e1 ** out["order"]
    if hit.size == 0 or hit[0] == 0:
        return out
    i = hit[0]
    sign = math.copysign(1.0, dev[i])
    start = sols[i - 1]
    f = lambda e: solve(ctrl, lam, e, start=start).P2_estimate / P2 - 1 - 0.1 * sign  # noqa: E731
    e10 = brentq(f, eps[i - 1], eps[i], xtol=1e-3 * eps[i], rtol=1e-4)
    sol = solve(ctrl, lam, e10, start=start)
    fine = solve(ctrl, lam, e10, tol=FINE_TOL, start=sol)
    out.update(eps_10=e10, side="above" if sign > 0 else "below",
               ratio_at_eps_10=sol.P2_estimate / P2,
               grid_check=abs(fine.P2_estimate - sol.P2_estimate) / abs(fine.P2_estimate),
               rho_min_at_eps_10=sol.rho_min, rho_max_at_eps_10=sol.rho_max)
    return out


def rerank(lam, n_search, seed):
    """Rank the top search gaits, the optima and the closed forms by P2 and by full-model
    <V>/eps^2 at each eps of RERANK_EPS."""
    from gaitsearch.search.driver import gaits, random_search

    cands = []
    for label, basis in (("optimum L=1 K=1", PAPER), ("optimum L=4 K=2", RICH)):
        c = optimum(basis, lam)
        if c is not None:
            cands.append((label, c))
    cands += [("travelling wave", gs.limits.travelling_wave()),
              ("standing wave", gs.limits.standing_wave())]
    # several near-optimal search gaits to re-rank: merge exact time shifts only
    table = random_search(RICH, lam, n_samples=n_search, seed=seed, n_keep=6, distinct_rtol=0.0)
    cands += [(f"search #{i + 1}", c) for i, c in enumerate(gaits(table, RICH))]
    rows = []
    for label, ctrl in cands:
        ev = gs.evaluate(ctrl, lam)
        prev = None
        for eps in RERANK_EPS:                  # increasing: each started from the one before
            try:
                sol = prev = solve(ctrl, lam, eps, start=prev)
                V, C, rmin, rmax = sol.P2_estimate, sol.C2_estimate, sol.rho_min, sol.rho_max
            except fm.FullModelError as exc:
                V = C = rmin = rmax = np.nan
                print(f"  {label} at eps = {eps}: {type(exc).__name__}")
            rows.append(dict(lam=lam, gait=label, P2=ev.P2, C2=ev.C2, amplitude=ev.amplitude,
                             eps=eps, V_over_eps2=V, C_over_eps2=C, rho_min=rmin, rho_max=rmax))
    df = pd.DataFrame(rows)
    df["V_over_C"] = df.V_over_eps2 / df.C_over_eps2
    # ranks with ties: values equal to the solver's accuracy (1e-4 relative; at lam = 0 the
    # optima of both bases and the travelling wave are one gait up to a shift) share a rank
    tied = lambda x: (x / x.abs().max()).round(4)  # noqa: E731
    for col, key in (("rank_P2", "P2"), ("rank_full", "V_over_eps2"),
                     ("rank_V_over_C", "V_over_C")):
        df[col] = df.groupby("eps")[key].transform(
            lambda x: tied(x).rank(ascending=False, method="min"))
    return df


def plot(sweep_df, eps10_df, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lams = sorted(sweep_df.lam.unique())
    plots.style()
    fig, axes = plt.subplots(2, len(lams), figsize=(4.2 * len(lams), 6.4), sharex="col",
                             gridspec_kw=dict(height_ratios=[2, 1]), squeeze=False,
                             layout="constrained")
    for col, lam in enumerate(lams):
        ax, ax2 = axes[0, col], axes[1, col]
        for (gait, g), marker in zip(sweep_df[sweep_df.lam == lam].groupby("gait", sort=False),
                                     "os^v"):
            line, = ax.semilogx(g.eps, g.ratio, marker=marker, ms=3,
                                label=f"{gait} ($P_2$={g.P2.iloc[0]:.4f})")
            e = eps10_df[(eps10_df.lam == lam) & (eps10_df.gait == gait)].eps_10
            if e.notna().any():
                ax.axvline(float(e.iloc[0]), color=line.get_color(), ls=":", lw=1)
            ax2.loglog(g.eps, g.rho_min, marker=marker, ms=3, color=line.get_color())
            ax2.loglog(g.eps, g.rho_max, marker=marker, ms=3, ls="--", color=line.get_color())
        ax.axhspan(0.9, 1.1, color="0.9", zorder=0, label="within 10% of the weak theory")
        ax.axhline(1.0, color="k", lw=0.8)
        ax.plot([], [], "k:", lw=1, label=r"$\varepsilon$ where 10% off (colour: gait)")
        ax.set_title(rf"$\lambda = {lam:g}$")
        ax.legend(fontsize=7)
        for level in (RHO_LOW, RHO_HIGH):
            ax2.axhline(level, color="0.5", lw=0.8, ls=":")
        ax2.set_xlabel(r"$\varepsilon$")
    axes[0, 0].set_ylabel(r"$\langle V\rangle / (\varepsilon^2 P_2)$")
    axes[1, 0].set_ylabel(r"$\rho/\tilde\rho$: min (—), max (--); dotted: run stops")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smoke run: two lambdas, coarse ladder")
    ap.add_argument("--n-search", type=int, default=3000, help="random_search evaluations")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    lams = [0.0, 100.0] if args.quick else LAMS
    step = 2 ** 0.5 if args.quick else 2 ** 0.25
    eps_ladder = [0.1 * step**i for i in range(int(math.log(EPS_MAX / 0.1) / math.log(step)) + 1)]
    t0 = time.perf_counter()

    sweep_rows, eps10_rows = [], []
    for lam in lams:
        gaits = {"optimum L=1 K=1": optimum(PAPER, lam), "optimum L=4 K=2": optimum(RICH, lam)}
        seen = {}
        for name, ctrl in gaits.items():
            if ctrl is None:
                continue
            P2 = gs.evaluate(ctrl, lam).P2
            twin = next((n for n, p in seen.items() if abs(p - P2) <= 1e-12 * abs(P2)), None)
            if twin is not None:
                print(f"lam = {lam:6g}  {name}: the same gait as {twin} (P2 = {P2:.5f})")
                continue
            seen[name] = P2
            rows, stop, sols = sweep(name, ctrl, lam, P2, eps_ladder)
            for r in rows:
                r["stop"] = stop
            sweep_rows += rows
            e10 = eps_at_10_percent(name, ctrl, lam, P2, rows, sols)
            e10.update(stop=stop, eps_last=rows[-1]["eps"] if rows else np.nan,
                       P2_grid=rows[0]["P2_grid"] if rows else np.nan,
                       P2_fd=fd_P2(ctrl, lam, FD_NY))
            eps10_rows.append(e10)
            print(f"lam = {lam:6g}  {name}: P2 = {P2:.5f}, eps -> 0 on grid {e10['P2_grid']:.5f}; "
                  f"correction ~ {e10['correction_coeff']:+.4f} eps^{e10['order']:.2f}; "
                  f"eps_10 = {e10['eps_10']:.3g} ({e10['side']}, grid check "
                  f"{e10['grid_check']:.1e}); sweep stopped at eps = {e10['eps_last']:.3g}: "
                  f"{stop}  [{time.perf_counter() - t0:.0f} s]", flush=True)
    sweep_df, eps10_df = pd.DataFrame(sweep_rows), pd.DataFrame(eps10_rows)

    rerank_frames = []
    for lam in ([100.0] if args.quick else RERANK_LAMS):
        df = rerank(lam, 500 if args.quick else args.n_search, args.seed)
        rerank_frames.append(df)
        for eps, g in df.groupby("eps"):
            best = g[g.rank_P2 == 1].gait.tolist()
            top = g[g.rank_full == 1].gait.tolist()
            tau = kendalltau(g.rank_P2, g.rank_full, nan_policy="omit").statistic
            moved = g[g.rank_P2 != g.rank_full]
            moved = dict(zip(moved.gait, zip(moved.rank_P2.astype(int),
                                             moved.rank_full.astype(int))))
            print(f"lam = {lam:g}, eps = {eps:g}: weak-theory best {best} -> full-model rank "
                  f"{sorted(set(g[g.gait.isin(best)].rank_full.astype(int)))}, full-model best "
                  f"{top} (<V>/eps^2 = {g.V_over_eps2.max():.4f}); Kendall tau = {tau:.2f}; "
                  f"moved (weak rank, full rank): {moved}",
                  flush=True)
    rerank_df = pd.concat(rerank_frames, ignore_index=True)

    OUT.mkdir(parents=True, exist_ok=True)
    params = dict(lams=lams, tol=TOL, fine_tol=FINE_TOL, rho_low=RHO_LOW, rho_high=RHO_HIGH,
                  eps_ladder=eps_ladder, rerank_eps=RERANK_EPS, n_search=args.n_search,
                  quick=args.quick)
    paths = [stamp(sweep_df, OUT / "full_model_breakdown.csv", script=__file__, params=params),
             stamp(eps10_df, OUT / "full_model_breakdown_eps10.csv", script=__file__,
                   params=params),
             stamp(rerank_df, OUT / "full_model_reranking.csv", script=__file__, params=params,
                   seeds=[args.seed])]
    plot(sweep_df, eps10_df, OUT / "full_model_breakdown.png")
    with pd.option_context("display.width", 200, "display.max_columns", 30):
        print(eps10_df[["lam", "gait", "P2", "P2_grid", "P2_fd", "order", "correction_coeff",
                        "eps_10", "side", "grid_check", "rho_min_at_eps_10", "stop",
                        "eps_last"]].to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    print("wrote", *paths, OUT / "full_model_breakdown.png")
    print(f"done in {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
