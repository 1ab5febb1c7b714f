"""Two extensions beyond the paper's problem, labelled as such.

(a) **The uniform chemical mode** (EXTENSION: outside the paper's admissible controls, eq.
    (17) asks for zero spatial mean of mu).  ``Basis(L, K=1, u_mean=True)`` adds the modes
    ``u1 = a cos(k omega t) + b sin(k omega t)`` (l = 0) to ``Basis(L, K=1)``; the certified
    optimum of both on a log grid of lambda, the gain ``P2*(u_mean) / P2*(admissible) - 1`` (>= 0:
    the bases are nested) and the share of the optimum's amplitude in the uniform mode.

(b) **The cost-to-amplitude ratio** (EXTENSION: the paper fixes C2 = 1/2 at amplitude 1).  The
    certified optimum at cost c in {1/4, 1/2, 1, 2} and amplitude 1, for the ansatz and for
    ``Basis(L=4, K=1)``.  Where no control reaches the cost within the amplitude bound
    (``c > max C2 = lambda_max(C, A)``) the row says "infeasible" and gives that maximum; the
    lambda where feasibility begins is located by root finding on ``lambda_max(C, A)(lam) = c``.
    Only the ratio matters:

        P2*(c, m) = m P2*(c/m, 1),

    because P2, C2 and the amplitude are all quadratic forms of the coefficients x: the map
    ``x -> sqrt(m) x`` multiplies each by m, so it carries the feasible set
    ``{C2 = c/m, amplitude <= 1}`` one-to-one onto ``{C2 = c, amplitude <= m}`` and every P2 by
    m; the suprema (and infeasibility) correspond.  Checked numerically for m in {1/2, 2}:
    ``optimize(basis, lam, cost=c, amplitude=m)`` against ``m * optimize(basis, lam,
    cost=c/m, amplitude=1)`` (relative difference, column ``identity_rel_error``).

Writes ``OUT/study_extensions.csv`` (part "u_mean" and part "cost_ratio", one row per basis,
lambda and setting), ``OUT/study_extensions_thresholds.csv`` (the lambda where each cost
becomes feasible) and ``OUT/study_extensions.png``.  Resolution (``GAITSEARCH_RESOLUTION``):
``full``: 25 lambdas from 1e-2 to 1e5; ``quick``: 8.
Run: ``python experiments/study_extensions.py``.
"""
from __future__ import annotations

import math
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import scipy.linalg as sla  # noqa: E402
from scipy.optimize import brentq  # noqa: E402

import gaitsearch as gs  # noqa: E402
from _references import basis_label  # noqa: E402
from _resolution import resolution  # noqa: E402
from gaitsearch.weak.forms import quadratic_forms  # noqa: E402
from gaitsearch.optimization.certified import Infeasible, optimize  # noqa: E402
from gaitsearch import plots  # noqa: E402
from gaitsearch.provenance import output_dir, stamp  # noqa: E402
from gaitsearch.search.driver import wave_measures  # noqa: E402

OUT = output_dir()
COSTS = [0.25, 0.5, 1.0, 2.0]
AMPLITUDES = [0.5, 2.0]          # m of the identity check
IDENTITY_RTOL = 1e-10
RATIO_BASES = {"ansatz": (1, 1), "L4K1": (4, 1)}


def lams_for(level: str) -> np.ndarray:
    return np.logspace(-2, 5, 25 if level == "full" else 8)


def uniform_share(gait) -> float:
    """Share of the optimum's amplitude carried by the uniform chemical modes (l = 0).

    The amplitude <f1^2 + u1^2> has no cross terms between l = 0 and l >= 1 (orthogonal in y),
    so the share is the quadratic form of A on the l = 0 coefficients over the amplitude."""
    x = gait.control.coeffs
    mask = gait.basis.index_arrays[3] == 0
    if not mask.any():
        return 0.0
    xu = np.where(mask, x, 0.0)
    return float(xu @ gait.forms.A @ xu / (x @ gait.forms.A @ x))


def u_mean_table(lams, Ls=(1, 4)) -> pd.DataFrame:
    """(a): certified optimum with and without the uniform chemical mode, and the gain."""
    rows = []
    for L in Ls:
        for lam in lams:
            pair = {}
            for u_mean in (False, True):
                basis = gs.Basis(L=L, K=1, u_mean=u_mean)
                g = optimize(basis, lam)
                pair[u_mean] = g
                rows.append(dict(part="u_mean", extension=basis.extension, L=L, K=1,
                                 u_mean=u_mean, size=basis.size, lam=float(lam), P2=g.P2,
                                 upper_bound=g.upper_bound, C2_mech=g.C2_mech, C2_chem=g.C2_chem,
                                 amplitude=g.amplitude, case=g.case,
                                 uniform_share=uniform_share(g), **wave_measures(g.control),
                                 basis=basis.describe()))
            gain = pair[True].P2 / pair[False].P2 - 1.0
            rows[-1]["gain"] = gain
            rows[-2]["gain"] = 0.0
    return pd.DataFrame(rows)


def max_cost(basis, lam) -> float:
    """The largest C2 at amplitude 1: the top generalised eigenvalue of (C, A)."""
    F = quadratic_forms(basis, lam)
    return float(sla.eigh(F.C, F.A, eigvals_only=True, subset_by_index=[F.size - 1,
                                                                         F.size - 1])[0])


def solve(basis, lam, cost, amplitude):
    """(P2, upper_bound, case) of the certified optimum, or (nan, nan, "infeasible")."""
    try:
        g = optimize(basis, lam, cost=cost, amplitude=amplitude)
    except Infeasible:
        return math.nan, math.nan, "infeasible"
    return g.P2, g.upper_bound, g.case


def identity_check(basis, lam, cost, m) -> dict:
    """P2*(c, m) against m P2*(c/m, 1): relative difference (0 where both are infeasible)."""
    lhs, _, case_l = solve(basis, lam, cost, m)
    rhs1, _, case_r = solve(basis, lam, cost / m, 1.0)
    rhs = m * rhs1
    same_feasibility = (case_l == "infeasible") == (case_r == "infeasible")
    if case_l == "infeasible" or case_r == "infeasible":
        rel = 0.0 if same_feasibility else math.inf
    else:
        # P2* vanishes on the boundary case (e.g. c = 1 at lam = 1): compare at the scale of m c
        rel = abs(lhs - rhs) / max(abs(lhs), abs(rhs), 1e-6 * m * cost)
    return dict(lhs=lhs, rhs=rhs, rel=rel, same_feasibility=same_feasibility)


def cost_ratio_table(lams, bases=RATIO_BASES, amplitudes=AMPLITUDES) -> pd.DataFrame:
    """(b): P2*(c, 1) for c in COSTS, infeasible rows marked, and the identity check."""
    rows = []
    for name, (L, K) in bases.items():
        basis = gs.Basis(L=L, K=K)
        for lam in lams:
            top = max_cost(basis, lam)
            for c in COSTS:
                P2, ub, case = solve(basis, lam, c, 1.0)
                checks = [identity_check(basis, lam, c, m) for m in amplitudes]
                rows.append(dict(part="cost_ratio", extension=True, basis=name, L=L, K=K,
                                 size=basis.size, lam=float(lam), cost=c, amplitude_bound=1.0,
                                 ratio=c, feasible=case != "infeasible", P2=P2, upper_bound=ub,
                                 case=case, max_cost=top,
                                 identity_m=",".join(f"{m:g}" for m in amplitudes),
                                 identity_rel_error=max(ch["rel"] for ch in checks),
                                 identity_same_feasibility=all(ch["same_feasibility"]
                                                               for ch in checks)))
    return pd.DataFrame(rows)


def thresholds(bases=RATIO_BASES, costs=COSTS, lo=1e-3, hi=1e6, n=40) -> pd.DataFrame:
    """The lambda from which each cost is feasible at amplitude 1 (root of max C2 = c in
    log lambda, between the scan points where feasibility changes); ``lam = 0`` for a cost
    feasible over the whole range and NaN for one never feasible on it."""
    rows = []
    scan = np.logspace(math.log10(lo), math.log10(hi), n)
    for name, (L, K) in bases.items():
        basis = gs.Basis(L=L, K=K)
        tops = np.array([max_cost(basis, lam) for lam in scan])
        top0 = max_cost(basis, 0.0)
        for c in costs:
            ok = tops >= c * (1 - 1e-10)
            changes = np.flatnonzero(ok[1:] != ok[:-1])
            if ok.all() and top0 >= c * (1 - 1e-10):
                lam_c, kind = 0.0, "feasible for every lambda >= 0"
            elif not ok.any():
                lam_c, kind = math.nan, f"infeasible on {lo:g}..{hi:g}"
            else:
                i = changes[0]
                # the optimiser's feasibility rule: c <= (1 + 1e-10) max C2, i.e. the sign of ok
                f = lambda s: max_cost(basis, 10.0**s) - c * (1 - 1e-10)  # noqa: E731
                lam_c = 10.0 ** brentq(f, math.log10(scan[i]), math.log10(scan[i + 1]),
                                       xtol=1e-12)
                kind = ("feasible above" if ok[-1] else "feasible below") + \
                    ("" if len(changes) == 1 else f" ({len(changes)} changes on the scan)")
            rows.append(dict(basis=name, size=basis.size, cost=c, max_cost_at_0=top0,
                             max_cost_at_hi=tops[-1], lam_threshold=lam_c, kind=kind))
    return pd.DataFrame(rows)


def figure(um: pd.DataFrame, cr: pd.DataFrame, th: pd.DataFrame, path):
    plots.style()
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.5), layout="constrained")
    ax = axes[0]
    for (L, u_mean), grp in um.groupby(["L", "u_mean"]):
        ax.semilogx(grp.lam, grp.P2, ls="--" if u_mean else "-", marker="." if u_mean else None,
                    label=f"$L = {L}$, $K = 1$" + (r" + uniform $u_1$ (ext.)" if u_mean else ""))
    ax.set(xlabel=r"$\lambda$", ylabel=r"certified optimum $P_2^*$",
           title="extension: uniform chemical mode")
    ax.legend(fontsize=7)
    ax = axes[1]
    ext = um[um.u_mean]
    for (L, grp), color in zip(ext.groupby("L"), ["tab:orange", "tab:red"]):
        ax.semilogx(grp.lam, 100 * grp.gain, marker="o", ms=3, color=color, label=f"gain, $L = {L}$")
        ax.semilogx(grp.lam, 100 * grp.uniform_share, ls=":", color=color,
                    label=f"uniform share of the amplitude, $L = {L}$")
    ax.set(xlabel=r"$\lambda$", ylabel="%",
           title=r"gain $P_2^*(u_{mean})/P_2^* - 1$, and uniform share")
    ax.legend(fontsize=7)
    ax = axes[2]
    colors = dict(zip(COSTS, ["tab:blue", "tab:green", "tab:orange", "tab:red"]))
    for (name, c), grp in cr.groupby(["basis", "cost"]):
        ax.loglog(grp.lam, grp.P2, color=colors[c], ls="-" if name == "ansatz" else "--",
                  marker=".", label=f"$c = {c:g}$, {basis_label(name)}")
        bad = grp[~grp.feasible]
        if len(bad) and name == "ansatz":
            level = cr.P2.min() / (2.0 if c < 2 else 4.0)
            ax.plot(bad.lam, np.full(len(bad), level), "x", color=colors[c], ms=6)
    for r in th[th.basis == "ansatz"].itertuples():
        if r.lam_threshold > 0:
            ax.axvline(r.lam_threshold, color=colors[r.cost], lw=0.7, ls=":")
    ax.set(xlabel=r"$\lambda$", ylabel=r"$P_2^*(c$, amplitude 1$)$",
           title=r"extension: cost $c$, amplitude 1 ($\times$: infeasible; dotted: threshold)")
    ax.legend(fontsize=6, ncol=2)
    plots.panel_labels(axes)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main():
    level = resolution()
    t0 = time.perf_counter()
    lams = lams_for(level)
    um = u_mean_table(lams)
    cr = cost_ratio_table(lams)
    th = thresholds()
    assert (um[um.u_mean].gain >= -1e-12).all(), "nested bases: the extension cannot lose"
    assert cr.identity_same_feasibility.all(), "identity: feasibility differs"
    assert (cr.identity_rel_error <= IDENTITY_RTOL).all(), cr.identity_rel_error.max()
    table = pd.concat([um, cr], ignore_index=True)
    OUT.mkdir(parents=True, exist_ok=True)
    params = dict(level=level, lams=lams.tolist(), costs=COSTS, identity_amplitudes=AMPLITUDES,
                  identity_rtol=IDENTITY_RTOL, u_mean_L=[1, 4], ratio_bases=RATIO_BASES,
                  omega=gs.OMEGA_PAPER, note="both parts are extensions beyond the paper")
    stamp(table, OUT / "study_extensions.csv", script=__file__, params=params, seeds=None)
    stamp(th, OUT / "study_extensions_thresholds.csv", script=__file__, params=params)
    figure(um, cr, th, OUT / "study_extensions.png")
    print("(a) EXTENSION uniform chemical mode: gain P2*(u_mean)/P2* - 1")
    for L, grp in um[um.u_mean].groupby("L"):
        i = grp.gain.idxmax()
        print(f"  L={L}: max gain {100 * grp.gain[i]:.3g}% at lam = {grp.lam[i]:g}, "
              f"min {100 * grp.gain.min():.3g}%, median {100 * grp.gain.median():.3g}%; "
              f"uniform share of amplitude at the max {100 * grp.uniform_share[i]:.3g}%")
    print("(b) EXTENSION cost-to-amplitude ratio (amplitude 1):")
    for r in th.itertuples():
        print(f"  {r.basis:6s} c={r.cost:<4g} {r.kind}"
              + (f" lam = {r.lam_threshold:.6g}" if r.lam_threshold > 0 else "")
              + f"  (max C2 at lam=0: {r.max_cost_at_0:.6g})")
    print(f"  identity P2*(c, m) = m P2*(c/m, 1), m in {AMPLITUDES}: worst relative error "
          f"{cr.identity_rel_error.max():.2e} over {len(cr)} (basis, lambda, c); feasibility "
          f"agrees everywhere: {bool(cr.identity_same_feasibility.all())}")
    print(f"study_extensions ({level}) in {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
