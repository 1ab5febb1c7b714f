"""Does the fast-turnover growth survive at finite amplitude?  The full model against lambda.

For the continuum optimum (``gaitsearch.continuum_optimum``: the weak theory's optimum over every
admissible control, a SegmentControl with edge layers of width ~lambda^-1/2 and f1 ~ lambda^(1/4)
at the edges) at 13 lambdas from 0 to 1e6 (quick: 5), the full model (eqs. (12), (13);
:mod:`gaitsearch.full_model`: spectral elements at the control's own knots, relative tolerance
``TOL`` on <V> and the cost) driven by ``eps (s1, u1)``, each solve started from the nearest
solved amplitude below it; P2 and C2 are the control's own (exact, segment forms):

1. **<V> against eps** on a geometric ladder from 0.05 (ratio 2^(1/4); quick 2^(1/2)) until the
   density leaves ``(RHO_FLOOR, RHO_CEILING) = (1e-3, 1e3)`` (DensityCollapseError /
   DensityBlowUpError) or the solver gives up; ``<V>/(eps^2 P2)`` and the full-model cost
   ``C/eps^2`` (eq. (18); ``-> C2`` of eq. (23)).
2. **eps_10**: the amplitude at which ``eps^2 P2`` is 10% off (Brent on the ladder's bracket),
   with a resolution check there (the same solve at a hundred times smaller tolerance).
3. **eps_max**: the largest eps before the density leaves its range (bisection to 2% between
   the last rung and the first that left the range, ``eps_max_bound = "bisected"``; only a
   density error counts as out of range).  Where the density stays in range over the whole
   ladder (``stop = "eps_max"``: up to EPS_MAX = 16, 8 in the quick mode) eps_max is only
   bounded below, by the ladder's top rung (15.2 in the full ladder, 6.4 in the quick one):
   ``eps_max_bound = "lower"``.  Where the solver fails first (``stop`` = SolverError or
   PeriodicStateError, on the ladder or in a bisection trial) the density was in range at the
   largest eps solved, which bounds eps_max below only: ``eps_max_bound = "solver"``.  In
   both cases so is ``eps_max_f1_peak``.
4. **<V> at fixed full-model cost**: for each cost level c, the eps with ``C(eps) = c`` (Brent)
   and the full model's <V> there, against the weak prediction ``c P2 / C2``.
5. **Scaling laws**: least-squares slopes against log lambda, over 1e2..1e6 and 1e4..1e6, of
   log eps_10, log eps_max (bisected values only: the lower bounds are left out, and the fits
   table counts the points and names the lambdas left out), the log of the second-order
   correction coefficient c
   (``<V>/(eps^2 P2) = 1 + c eps^2 + ...``), log P2 and log <V> at each fixed cost; beside them
   the control's pointwise peaks ``f1_peak = max |f1|`` and ``u1_peak = max |u1|`` (over y and
   t) and ``eps_max * f1_peak`` (the breakdown amplitude against the peak mechanical forcing).

Writes ``data/full_model_lambda_sweep.csv`` (the ladders), ``data/full_model_lambda.csv`` (one
row per lambda), ``data/full_model_lambda_fits.csv`` (the slopes) and
``data/full_model_lambda.png``.  Run: ``python experiments/full_model_lambda.py`` (resolution
from ``GAITSEARCH_RESOLUTION``, :func:`_resolution.resolution`; quick: 5 lambdas, ladder ratio
2^(1/2); full: 13 lambdas, ratio 2^(1/4)).
"""
import math
import time
from concurrent.futures import ProcessPoolExecutor

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from scipy.optimize import brentq  # noqa: E402

import gaitsearch as gs  # noqa: E402
from gaitsearch import full_model as fm  # noqa: E402
from gaitsearch import plots  # noqa: E402
from _resolution import resolution  # noqa: E402
from gaitsearch.provenance import output_dir, stamp  # noqa: E402

OUT = output_dir()
LAMS_FULL = [0.0, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1e3, 1e4, 3e4, 1e5, 3e5, 1e6]
LAMS_QUICK = [0.0, 10.0, 100.0, 1e4, 1e6]
RHO_FLOOR, RHO_CEILING = 1e-3, 1e3
EPS0, EPS_MAX = 0.05, 16.0
COSTS = [1e-2, 0.1, 0.5, 2.0]
FIT_RANGES = [(1e2, 1e6), (1e4, 1e6)]
TOL = 1e-4               # relative tolerance of every full-model solve on <V> and the cost
RANGE_TOL = 1e-3         # the eps_max bisection asks only whether the density stays in range


def settings(level):
    full = level == "full"
    return dict(lams=LAMS_FULL if full else LAMS_QUICK, step=2 ** 0.25 if full else 2 ** 0.5,
                eps_top=EPS_MAX if full else EPS_MAX / 2, workers=2)


def solve(ctrl, lam, eps, start=None, tol=TOL):
    return fm.periodic_state(ctrl, lam, eps, tol=tol, start=start, rho_floor=RHO_FLOOR,
                             rho_ceiling=RHO_CEILING)


def ladder(ctrl, lam, P2, step, eps_top):
    """<V> along the eps ladder until the density leaves its range or the solver fails;
    each rung started from the one below.  Returns the rows, why it stopped, the first eps
    not solved and the solutions."""
    rows, sols, stop = [], [], "eps_max"
    eps = EPS0
    while eps <= eps_top * (1 + 1e-9):
        try:
            sol = solve(ctrl, lam, eps, start=sols[-1] if sols else None)
        except fm.FullModelError as exc:
            stop = type(exc).__name__
            break
        sols.append(sol)
        rows.append(dict(lam=lam, eps=eps, V=sol.mean_V, V_over_eps2=sol.P2_estimate,
                         ratio=sol.P2_estimate / P2, C=sol.cost, C_over_eps2=sol.C2_estimate,
                         rho_min=sol.rho_min, rho_max=sol.rho_max,
                         newton_iterations=sol.iterations, Nt=sol.grid[0], p=sol.mesh.p))
        eps *= step
    return rows, stop, eps, sols


def eps_max(ctrl, lam, ok, bad):
    """Bisection (in log eps, to 2%) for the largest eps whose periodic state stays in range;
    ``ok`` the solution at the lower end (each trial starts from the largest solved below),
    ``bad`` an eps whose density left the range.  Returns ``(eps, bound)``: "bisected", or
    "solver" where a trial's solve failed (its density unknown: the lower end bounds eps_max
    below only)."""
    lo = ok.eps
    while bad / lo > 1.02:
        mid = math.sqrt(lo * bad)
        try:
            ok = solve(ctrl, lam, mid, start=ok, tol=RANGE_TOL)
            lo = mid
        except fm.DensityError:
            bad = mid
        except fm.FullModelError:
            return lo, "solver"
    return lo, "bisected"


def eps_10(ctrl, lam, P2, rows, sols):
    """Root of ``|<V>/(eps^2 P2) - 1| = 0.1`` bracketed by the ladder; NaN if not reached."""
    dev = np.array([r["ratio"] - 1 for r in rows])
    hit = np.flatnonzero(np.abs(dev) >= 0.1)
    if hit.size == 0 or hit[0] == 0:
        return math.nan, "", math.nan
    i = hit[0]
    sign = math.copysign(1.0, dev[i])
    start = sols[i - 1]
    f = lambda e: solve(ctrl, lam, e, start).P2_estimate / P2 - 1 - 0.1 * sign  # noqa: E731
    e10 = brentq(f, rows[i - 1]["eps"], rows[i]["eps"], xtol=1e-4, rtol=1e-3)
    sol = solve(ctrl, lam, e10, start)
    refined = solve(ctrl, lam, e10, sol, tol=TOL / 100).mean_V
    return e10, "above" if sign > 0 else "below", abs(refined - sol.mean_V) / abs(refined)


def at_cost(ctrl, lam, rows, sols, c):
    """(eps, <V>) with full-model cost C(eps) = c, bracketed by the ladder; NaNs outside."""
    C = np.array([r["C"] for r in rows])
    hit = np.flatnonzero(C >= c)
    if hit.size == 0 or hit[0] == 0:
        return math.nan, math.nan
    i = hit[0]
    start = sols[i - 1]
    e = brentq(lambda x: solve(ctrl, lam, x, start).cost - c, rows[i - 1]["eps"],
               rows[i]["eps"], xtol=1e-5, rtol=1e-4)
    return e, solve(ctrl, lam, e, start).mean_V


def one_lambda(args):
    """Everything for one lambda (a worker task)."""
    lam, step, eps_top = args
    t0 = time.perf_counter()
    gait = gs.continuum_optimum(lam)
    ctrl = gait.control
    values = ctrl.values()
    P2, C2 = values["P2"], values["C2"]
    rows, stop, bad, sols = ladder(ctrl, lam, P2, step, eps_top)
    e10, side, check = eps_10(ctrl, lam, P2, rows, sols)
    if stop == "eps_max":             # in range up to the ladder's top: a lower bound
        emax, bound = rows[-1]["eps"], "lower"
    elif stop in ("DensityCollapseError", "DensityBlowUpError"):
        emax, bound = eps_max(ctrl, lam, sols[-1], bad)
    else:                             # the solver failed in range: a lower bound
        emax, bound = rows[-1]["eps"], "solver"
    # the second-order correction <V>/(eps^2 P2) = 1 + c eps^2 + ... from the two smallest eps
    # (their difference cancels the grid error of the eps -> 0 limit, ~1e-5)
    (e1, r1), (e2, r2) = ((r["eps"], r["ratio"]) for r in rows[:2])
    f1_peak, u1_peak = peaks(ctrl)
    summary = dict(lam=lam, P2=P2, C2=C2, P2_continuum=gait.P2, eps_10=e10, side=side,
                   grid_check=check, eps_max=emax, eps_max_bound=bound, f1_peak=f1_peak, u1_peak=u1_peak,
                   eps_max_f1_peak=emax * f1_peak, stop=stop, ratio_at_eps0=r1,
                   correction_coeff=(r2 - r1) / (e2**2 - e1**2))
    for c in COSTS:
        e, V = at_cost(ctrl, lam, rows, sols, c)
        summary[f"eps_at_C{c:g}"] = e
        summary[f"V_at_C{c:g}"] = V
        summary[f"weak_V_at_C{c:g}"] = c * P2 / C2
    summary["seconds"] = time.perf_counter() - t0
    print(f"lam = {lam:8g}: P2 = {P2:.4f}, eps_10 = {e10:.3g} ({side}, grid check "
          f"{check:.1e}), eps_max {'=' if bound == 'bisected' else '>='} {emax:.3g} ({stop}), correction {summary['correction_coeff']:+.3f}"
          f" eps^2; <V> at C = {COSTS[-1]:g}: {summary[f'V_at_C{COSTS[-1]:g}']:.4g} (weak "
          f"{summary[f'weak_V_at_C{COSTS[-1]:g}']:.4g})  [{summary['seconds']:.0f} s]", flush=True)
    return rows, summary


def peaks(ctrl):
    """``(max |f1|, max |u1|)`` over y and t of a SegmentControl (K harmonics: bounded by the
    sum of the harmonics' moduli, exact for K = 1), sampled geometrically towards both edges."""
    d = np.geomspace(1e-9, 0.5, 4000)
    side, d = np.r_[-np.ones(d.size), np.ones(d.size)], np.r_[d, d]
    f1 = np.abs(ctrl.complex_fields(None, 1, side, d)[0]).sum(axis=0)
    u1 = np.abs(ctrl.complex_fields(None, 0, side, d)[1]).sum(axis=0)
    return float(f1.max()), float(u1.max())


BOUNDED = ("eps_max", "eps_max_f1_peak")   # lower bounds where eps_max_bound != "bisected"


def fit_slope(x, y, lo, hi, use=None):
    """``(slope, prefactor, points)`` of the least-squares power law through the finite y with
    x in [lo, hi] (and ``use``, where given)."""
    ok = np.isfinite(y) & (x >= lo) & (x <= hi)
    if use is not None:
        ok &= use
    if ok.sum() < 2:
        return math.nan, math.nan, int(ok.sum())
    slope, intercept = np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)
    return float(slope), float(math.exp(intercept)), int(ok.sum())


def fit_table(summary, quantities):
    """The power-law fits of each quantity over FIT_RANGES; eps_max and eps_max_f1_peak over
    their bisected values only (``excluded``: the lambdas in range left out as lower bounds)."""
    lam = summary.lam.to_numpy()
    lower = summary.eps_max_bound.to_numpy() != "bisected"
    fits = []
    for lo, hi in FIT_RANGES:
        for col in quantities:
            use = ~lower if col in BOUNDED else None
            slope, pref, n = fit_slope(lam, np.abs(summary[col].to_numpy()), lo, hi, use)
            left_out = lam[lower & (lam >= lo) & (lam <= hi)] if col in BOUNDED else []
            fits.append(dict(quantity=col, lambda_from=lo, lambda_to=hi, exponent=slope,
                             prefactor=pref, points=n,
                             excluded=" ".join(f"{v:g}" for v in left_out)))
            print(f"|{col}| ~ {pref:.3g} lambda^{slope:.3f} for {lo:g} <= lambda <= {hi:g} "
                  f"({n} points" + (f"; lower bounds left out at lambda = {fits[-1]['excluded']}"
                                    if len(left_out) else "") + ")")
    return pd.DataFrame(fits)


def plot(sweep, summary, path):
    """(a) <V>/(eps^2 P2) against eps at each lambda; (b) the breakdown amplitudes; (c) the speed
    at a fixed full-model cost against the weak theory's P2/C2."""
    plots.style()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4), layout="constrained")
    cmap = plt.get_cmap("viridis")
    lams = sorted(sweep.lam.unique())
    for i, lam in enumerate(lams):
        g = sweep[sweep.lam == lam]
        axes[0].semilogx(g.eps, g.ratio, "o-", ms=2.5, color=cmap(i / max(len(lams) - 1, 1)),
                         label=rf"$\lambda = {plots.tex_number(lam)}$")
    axes[0].axhspan(0.9, 1.1, color="0.9", zorder=0, label="within 10%")
    axes[0].set(xlabel=r"amplitude $\varepsilon$",
                ylabel=r"$\langle V\rangle / (\varepsilon^2 P_2)$",
                title="the full model against the weak theory")
    axes[0].legend(fontsize=6, ncol=2)
    pos = summary[summary.lam > 0]
    axes[1].loglog(pos.lam, pos.eps_10, "o-", label=r"$\varepsilon_{10}$ (10% off the weak theory)")
    exact, lower = pos[pos.eps_max_bound == "bisected"], pos[pos.eps_max_bound != "bisected"]
    axes[1].loglog(exact.lam, exact.eps_max, "s--",
                   label=r"$\varepsilon_{\max}$ (density in $[10^{-3}, 10^3]$)")
    if len(lower):
        axes[1].loglog(lower.lam, lower.eps_max, "^", mfc="none", color="C1",
                       label=r"$\varepsilon_{\max} \geq$ (in range where the ladder ends)")
    axes[1].set(xlabel=r"turnover $\lambda$", ylabel=r"amplitude $\varepsilon$",
                title="where the weak theory breaks down")
    axes[1].legend(fontsize=8)
    for c, marker in zip(COSTS, "o^sv"):
        axes[2].loglog(pos.lam, pos[f"V_at_C{c:g}"] / c, marker + "-",
                       label=rf"full model, $C = {c:g}$")
    axes[2].loglog(pos.lam, pos.P2 / pos.C2, "k:", label=r"weak theory $P_2 / C_2$")
    axes[2].set(xlabel=r"turnover $\lambda$", ylabel=r"$\langle V\rangle / C$",
                title="the speed at a fixed full-model cost")
    axes[2].legend(fontsize=7)
    plots.panel_labels(axes)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main():
    level = resolution()
    cfg = settings(level)
    t0 = time.perf_counter()
    tasks = [(lam, cfg["step"], cfg["eps_top"]) for lam in cfg["lams"]]
    with ProcessPoolExecutor(cfg["workers"]) as pool:
        results = list(pool.map(one_lambda, tasks))
    sweep = pd.DataFrame([r for rows, _ in results for r in rows])
    summary = pd.DataFrame([s for _, s in results])
    quantities = ["eps_10", "eps_max", "eps_max_f1_peak", "f1_peak", "correction_coeff",
                  "P2"] + [f"V_at_C{c:g}" for c in COSTS]
    fits = fit_table(summary, quantities)
    OUT.mkdir(exist_ok=True)
    params = dict(level=level, tol=TOL, range_tol=RANGE_TOL, rho_floor=RHO_FLOOR, rho_ceiling=RHO_CEILING, eps0=EPS0,
                  eps_max=EPS_MAX, costs=COSTS, **{k: v for k, v in cfg.items()})
    paths = [stamp(sweep, OUT / "full_model_lambda_sweep.csv", script=__file__, params=params),
             stamp(summary, OUT / "full_model_lambda.csv", script=__file__, params=params),
             stamp(fits, OUT / "full_model_lambda_fits.csv", script=__file__, params=params)]
    plot(sweep, summary, OUT / "full_model_lambda.png")
    with pd.option_context("display.width", 220, "display.max_columns", 40):
        print(summary.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    print("wrote", *paths, OUT / "full_model_lambda.png")
    print(f"done in {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
