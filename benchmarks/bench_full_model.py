"""Time for one periodic-state solve of the full model at 1e-4 relative accuracy in <V>.

Run: ``python benchmarks/bench_full_model.py``; prints a table and writes
``data/bench_full_model.csv`` (with a ``.meta.json`` provenance record).

For two cases (the travelling wave at lam = 0 and the certified optimum of Basis(L=4, K=1) at
lam = 100, both at eps = 0.5):

1. a reference <V>: SDIRK4 with Nt = 256 steps per period on Ny = 1024 and 2048 cells,
   Richardson-extrapolated in 1/Ny (the scheme is second order in y, fourth in t);
2. the resolution: the smallest Ny of a ladder from which on the spatial error (at Nt = 256)
   stays below 0.7e-4, then the smallest Nt from which on the time error (against Nt = 256 on
   that Ny) stays below 0.3e-4, so that the total error is below 1e-4;
3. the time of :func:`gaitsearch.full_model.periodic_state` at that grid (best of 5, compiled);
4. scipy's ``solve_ivp`` (BDF and Radau, best of 3, with the analytic sparse Jacobian) on the same
   semi-discretisation (:class:`gaitsearch.full_model.SemiDiscretisation`, same Ny), period map
   iterated from rho = rho_tilde until ``max |Phi(r) - r| <= 1e-6 eps^2`` (enough for 1e-5 in
   <V>; a stricter criterion would not be met at the tolerances scipy needs), with the loosest
   ``rtol`` (atol = rtol) of a ladder from which on its time error is below the same 0.3e-4,
   V sampled from the dense output at the same Nt points.
"""
import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp

import gaitsearch as gs
from gaitsearch import full_model as fm
from gaitsearch.provenance import stamp

OUT = Path(__file__).resolve().parents[1] / "data"
TARGET = 1e-4
NY_LADDER = [64, 96, 128, 160, 192, 256, 320, 384, 512, 768]
NT_LADDER = [12, 16, 24, 32, 48, 64, 96, 128]
RTOL_LADDER = [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9]


def cases():
    from gaitsearch.optimization.certified import optimize

    return [("travelling wave", gs.limits.travelling_wave(), 0.0),
            ("optimum L=4 K=1", optimize(gs.Basis(L=4, K=1), 100.0).control, 100.0)]


def first_from_which_on(errors, bound):
    """Index of the first entry from which on every error is below bound."""
    ok = np.asarray(errors) < bound
    if not ok[-1]:
        raise RuntimeError(f"the ladder never reaches {bound:g}: {errors}")
    bad = np.flatnonzero(~ok)
    return 0 if bad.size == 0 else int(bad[-1]) + 1


def best_time(fn, repeat=5):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def scipy_periodic_state(ctrl, lam, eps, Ny, Nt, method, rtol, max_periods=40):
    """Period map by solve_ivp on the same semi-discretisation; plain iteration."""
    sd = fm.SemiDiscretisation(ctrl, lam, eps, Ny)
    T = sd.period
    t_steps = np.arange(Nt) * T / Nt
    x = np.ones(Ny)
    nfev = 0
    for p in range(1, max_periods + 1):
        sol = solve_ivp(sd.rhs, (0.0, T), x, method=method, jac=sd.jac, rtol=rtol, atol=rtol,
                        dense_output=True)
        if not sol.success:
            raise RuntimeError(sol.message)
        nfev += sol.nfev
        g = sol.y[:, -1]
        if np.max(np.abs(g - x)) <= 1e-6 * eps**2:
            V = np.array([sd.velocity(t, sol.sol(t)) for t in t_steps])
            return V.mean(), p, nfev
        x = g
    raise RuntimeError("no periodic state")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--eps", type=float, default=0.5)
    args = ap.parse_args(argv)
    eps = args.eps
    rows = []
    fm.periodic_state(gs.limits.travelling_wave(), 0.0, 0.1, grid=(8, 16))   # compile / load
    for name, ctrl, lam in cases():
        t0 = time.perf_counter()
        P = {Ny: fm.mean_velocity(ctrl, lam, eps, grid=(256, Ny)) for Ny in (1024, 2048)}
        ref = (4 * P[2048] - P[1024]) / 3
        print(f"{name}, lam = {lam:g}, eps = {eps:g}: reference <V> = {ref:.10g} "
              f"(<V>/eps^2 = {ref / eps**2:.8f}; Richardson correction "
              f"{abs(P[2048] - ref) / abs(ref):.1e}; {time.perf_counter() - t0:.1f} s)")
        err = lambda v, r=ref: abs(v - r) / abs(r)  # noqa: E731
        # grid: the smallest Ny from which on the spatial error (at Nt = 256) stays below
        # 0.7e-4, and the smallest Nt from which on the time error (against Nt = 256 on the same
        # Ny) stays below 0.3e-4: the total is then below 1e-4 whatever the signs (errors of
        # opposite sign can cancel at one grid, which is why a single grid is not enough)
        space = [err(fm.mean_velocity(ctrl, lam, eps, grid=(256, n))) for n in NY_LADDER]
        Ny = NY_LADDER[first_from_which_on(space, 0.7 * TARGET)]
        semi = fm.mean_velocity(ctrl, lam, eps, grid=(256, Ny))        # time-converged, this Ny
        timing = [err(fm.mean_velocity(ctrl, lam, eps, grid=(n, Ny)), semi) for n in NT_LADDER]
        Nt = NT_LADDER[first_from_which_on(timing, 0.3 * TARGET)]
        seconds, sol = best_time(lambda: fm.periodic_state(ctrl, lam, eps, grid=(Nt, Ny)))
        rows.append(dict(case=name, lam=lam, eps=eps, method="gaitsearch SDIRK4", Nt=Nt, Ny=Ny,
                         rtol=np.nan, seconds=seconds, periods=sol.periods, nfev=np.nan,
                         time_error=err(sol.mean_V, semi), rel_error=err(sol.mean_V),
                         P2_estimate=sol.P2_estimate))
        print(f"  spatial errors {dict(zip(NY_LADDER, np.round(space, 7)))}")
        print(f"  time errors at Ny = {Ny}: {dict(zip(NT_LADDER, np.round(timing, 7)))}")
        print(f"  SDIRK4 at (Nt, Ny) = ({Nt}, {Ny}): {seconds * 1e3:.1f} ms, {sol.periods} "
              f"periods, error {err(sol.mean_V):.1e}")
        # scipy on the same semi-discretisation, to the same time-integration budget
        for method in ("BDF", "Radau"):
            results = []
            for rtol in RTOL_LADDER:
                t1 = time.perf_counter()
                V, periods, nfev = scipy_periodic_state(ctrl, lam, eps, Ny, Nt, method, rtol)
                results.append((rtol, time.perf_counter() - t1, V, periods, nfev))
            i = first_from_which_on([err(r[2], semi) for r in results], 0.3 * TARGET)
            rtol, _, V, periods, nfev = results[i]
            seconds, _ = best_time(lambda: scipy_periodic_state(ctrl, lam, eps, Ny, Nt, method,
                                                                 rtol), repeat=3)
            rows.append(dict(case=name, lam=lam, eps=eps, method=f"solve_ivp {method}", Nt=Nt,
                             Ny=Ny, rtol=rtol, seconds=seconds, periods=periods, nfev=nfev,
                             time_error=err(V, semi), rel_error=err(V), P2_estimate=V / eps**2))
            print(f"  solve_ivp {method} at rtol = atol = {rtol:g}: {seconds:.3f} s, {periods} "
                  f"periods, {nfev} rhs calls, time error {err(V, semi):.1e}, error "
                  f"{err(V):.1e}")
    table = pd.DataFrame(rows)
    base = table[table.method == "gaitsearch SDIRK4"].set_index("case").seconds
    table["speedup_vs_this"] = table.seconds / table.case.map(base)
    with pd.option_context("display.width", 160):
        print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    OUT.mkdir(exist_ok=True)
    path = stamp(table, OUT / "bench_full_model.csv", script=__file__,
                 params=dict(eps=eps, target=TARGET, ny_ladder=NY_LADDER, nt_ladder=NT_LADDER,
                             rtol_ladder=RTOL_LADDER))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
