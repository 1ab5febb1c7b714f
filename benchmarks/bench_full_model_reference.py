"""The full model against its independent spectral-element reference: time at equal accuracy,
the error estimate, and the cost of the adjoint gradient.

Run: ``python benchmarks/bench_full_model_reference.py`` (about 15 minutes on one core;
``--quick``: the edge-layer gait at lambda = 1e4 only, shorter ladders); writes
``data/bench_full_model_reference.csv`` (every run), ``..._summary.csv`` (CPU time at each
target accuracy and the ratio) and ``..._gradient.csv`` (gradient against solve), each with a
``.meta.json`` record (machine, load before and after).

Gaits, all at eps = 0.5: two smooth ones (the travelling wave at lambda = 0, the certified
optimum of Basis(L=4) at lambda = 100) and the edge-layer continuum optima
``gs.continuum_optimum(lam).control`` at lambda = 1e4 and 1e6 (layers of width ~lambda^-1/2,
u1 jumping at the seam).

Methods, in one process, alternated rung by rung, CPU time (``time.process_time``) best of 3
(the reference best of 2), BLAS single-threaded:

* **solver, fixed grid**: :func:`gaitsearch.full_model.periodic_state` on the resolution
  levels j = 0 .. 6 (degree 4 + 2 j, Nt = 5 + 4 j time points), one Newton solve each;
* **solver, tol**: the same with ``tol`` = 1e-4 .. 1e-10 (levels refined until two agree; the
  default is tol = 1e-4), with its ``error_estimate``;
* **reference**: ``tests/full_model_reference.py`` (Chebyshev collocation in log density on
  elements at the control's knots and the seam, scipy Radau, nothing compiled, no code shared
  with the solver) on a ladder of (degree n, rtol), its elements those of :func:`gaits`.

Errors are relative to the solver at level 8 (degree 20), whose agreement with the
reference's finest run is printed and stored (``truth_gap``).  For each target accuracy
1e-4 .. 1e-9 the summary gives the least CPU time of any run of each method within it, and
the ratio reference / solver (fixed grid, and at ``tol`` = the target).

Gradient: :func:`gaitsearch.full_model.periodic_adjoint.solution_gradient` (both <V> and the
cost, by the adjoint) at the default tolerance and at 1e-9, against one Newton solve on the
same grid from rest and against the tolerance-driven solve itself (best of 5).
"""
import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

import gaitsearch as gs
from gaitsearch.full_model import periodic
from gaitsearch.full_model.periodic_adjoint import solution_gradient
from threadpoolctl import threadpool_limits
from gaitsearch.optimization.certified import optimize
from gaitsearch.provenance import stamp

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import full_model_reference as ref  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "data"
EPS = 0.5
TARGETS = [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9]
LEVELS = list(range(7))
TOLS = [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10]
REF_LADDER = [(4, 1e-5), (6, 1e-6), (8, 1e-7), (10, 1e-8), (12, 1e-9), (14, 1e-10),
              (16, 1e-11)]
TRUTH_LEVEL = 8


def gaits(quick):
    """``(name, kind, lambda, control, the reference's element ends)`` (None: its default,
    the control's knots or four equal elements; eight for the L = 4 optimum, whose modes four
    elements resolve only slowly: 2e-8 at degree 16)."""
    out = [("continuum optimum", "edge", 1e4, gs.continuum_optimum(1e4).control, None)]
    if quick:
        return out
    return [("travelling wave", "smooth", 0.0, gs.limits.travelling_wave(), None),
            ("Basis(L=4) optimum", "smooth", 100.0, optimize(gs.Basis(L=4), 100.0).control,
             np.linspace(0.0, 0.5, 5)),
            *out,
            ("continuum optimum", "edge", 1e6, gs.continuum_optimum(1e6).control, None)]


def cpu(fn, repeat):
    """``(best CPU seconds, result)`` of ``repeat`` calls."""
    best, out = np.inf, None
    for _ in range(repeat):
        c0 = time.process_time()
        out = fn()
        best = min(best, time.process_time() - c0)
    return best, out


def grid_of(ctrl, j):
    Nt, p = periodic.level(ctrl, EPS, j)
    return Nt, p


def run_gait(name, kind, lam, ctrl, dnodes, quick):
    """Every run of the three methods on one gait, alternated rung by rung."""
    truth = periodic.periodic_state(ctrl, lam, EPS, grid=grid_of(ctrl, TRUTH_LEVEL))
    levels = LEVELS[:5] if quick else LEVELS
    tols = TOLS[::2] if quick else TOLS
    ladder = REF_LADDER[:5] if quick else REF_LADDER
    rungs = max(len(levels), len(tols), len(ladder))
    rows = []
    err = lambda v: abs(v / truth.mean_V - 1)  # noqa: E731
    errc = lambda c: abs(c / truth.cost - 1)  # noqa: E731
    base = dict(gait=name, kind=kind, lam=lam, eps=EPS)
    for i in range(rungs):
        done = len(rows)
        if i < len(levels):
            Nt, p = grid_of(ctrl, levels[i])
            s, sol = cpu(lambda: periodic.periodic_state(ctrl, lam, EPS, grid=(Nt, p)), 3)
            rows.append(dict(base, method="solver, fixed grid", setting=f"p={p} Nt={Nt}",
                             Nt=Nt, degree=p, unknowns=Nt * (sol.grid[1] + 1), cpu_s=s,
                             error=err(sol.mean_V), cost_error=errc(sol.cost),
                             error_estimate=np.nan))
        if i < len(tols):
            tol = tols[i]
            s, sol = cpu(lambda: periodic.periodic_state(ctrl, lam, EPS, tol=tol), 3)
            rows.append(dict(base, method="solver, tol", setting=f"tol={tol:g}", tol=tol,
                             Nt=sol.grid[0], degree=sol.mesh.p,
                             unknowns=sol.grid[0] * (sol.grid[1] + 1), cpu_s=s,
                             error=err(sol.mean_V), cost_error=errc(sol.cost),
                             error_estimate=sol.error_estimate))
        if i < len(ladder):
            n, rtol = ladder[i]
            s, st = cpu(lambda: ref.periodic_state(ctrl, lam, EPS, n=n, rtol=rtol,
                                                   dnodes=dnodes), 2)
            rows.append(dict(base, method="reference", setting=f"n={n} rtol={rtol:g}", n=n,
                             rtol=rtol, cpu_s=s, error=err(st.mean_V),
                             cost_error=errc(st.cost), error_estimate=np.nan,
                             periods=st.periods))
        print(pd.DataFrame(rows[done:])[["method", "setting", "cpu_s", "error"]]
              .to_string(index=False, header=False), flush=True)
    finest = [r for r in rows if r["method"] == "reference"][-1]
    for r in rows:
        r["truth_gap"] = finest["error"]
    return rows


def summary(df):
    out = []
    for (name, lam), g in df.groupby(["gait", "lam"], sort=False):
        for a in TARGETS:
            def least(method):
                ok = g[(g.method == method) & (g.error <= a) & (g.cost_error <= a)]
                return (ok.cpu_s.min(), ok.loc[ok.cpu_s.idxmin(), "setting"]) if len(ok) \
                    else (np.nan, "")
            fixed, fs = least("solver, fixed grid")
            reference, rs = least("reference")
            at_tol = g[(g.method == "solver, tol") & np.isclose(g.tol, a)]
            tol_s = float(at_tol.cpu_s.iloc[0]) if len(at_tol) else np.nan
            tol_ok = bool(len(at_tol) and at_tol.error.iloc[0] <= a)
            out.append(dict(gait=name, lam=lam, kind=g.kind.iloc[0], target=a,
                            solver_fixed_s=fixed, solver_fixed=fs, solver_tol_s=tol_s,
                            solver_tol_within=tol_ok, reference_s=reference, reference=rs,
                            ratio_fixed=reference / fixed, ratio_tol=reference / tol_s))
    return pd.DataFrame(out)


def gradient_rows(cases):
    rows = []
    for name, kind, lam, ctrl, _ in cases:
        for tol in (1e-4, 1e-9):
            t_tol, sol = cpu(lambda: periodic.periodic_state(ctrl, lam, EPS, tol=tol), 5)
            grid = (sol.grid[0], sol.mesh)
            t_one, _ = cpu(lambda: periodic.periodic_state(ctrl, lam, EPS, grid=grid), 5)
            t_grad, S = cpu(lambda: solution_gradient(sol), 5)
            rows.append(dict(gait=name, kind=kind, lam=lam, eps=EPS, tol=tol, Nt=grid[0],
                             degree=sol.mesh.p, solve_s=t_one, tol_solve_s=t_tol,
                             gradient_s=t_grad, gradient_over_solve=t_grad / t_one,
                             gradient_over_tol_solve=t_grad / t_tol,
                             adjoint_gmres=S.gmres_iterations))
            print(rows[-1], flush=True)
    return pd.DataFrame(rows)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", type=Path, default=OUT, help="folder for the tables (data/)")
    args = ap.parse_args()
    load0 = os.getloadavg()
    with threadpool_limits(1, "blas"):
        cases = gaits(args.quick)
        periodic.periodic_state(cases[0][3], cases[0][2], EPS, grid=(5, 4))   # compile/load
        rows = []
        for case in cases:
            print(f"--- {case[0]}, lambda = {case[2]:g}", flush=True)
            rows += run_gait(*case, args.quick)
        df = pd.DataFrame(rows)
        summ = summary(df)
        grad = gradient_rows(cases)
    params = dict(eps=EPS, targets=TARGETS, levels=LEVELS, tols=TOLS, ref_ladder=REF_LADDER,
                  truth_level=TRUTH_LEVEL, quick=args.quick, load_before=load0,
                  load_after=os.getloadavg(), timing="process CPU, best of 3 (reference 2)")
    print(summ.to_string(index=False, float_format="%.3g"))
    name = "bench_full_model_reference"
    for table, suffix in ((df, ""), (summ, "_summary"), (grad, "_gradient")):
        path = stamp(table, args.out / f"{name}{suffix}.csv", script=__file__, params=params)
        print("wrote", path)


if __name__ == "__main__":
    main()
