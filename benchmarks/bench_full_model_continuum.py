"""The full model at the continuum optima: accuracy of the default grid, time against error,
scipy's solve_ivp beside it, and the eps -> 0 limit against the continuum P2.

Run: ``python benchmarks/bench_full_model_continuum.py`` (all cases; ``--quick``: lambda = 1e6
only, short ladders; ``--rule``: also the default grid's error at 13 lambdas from 0 to 1e6);
prints tables and writes ``bench_full_model_continuum.csv`` (time against error),
``bench_full_model_continuum_limits.csv`` (eps -> 0) and, with ``--rule``,
``bench_full_model_continuum_rule.csv`` into :func:`gaitsearch.provenance.output_dir`
(``GAITSEARCH_OUTPUT``; ``results/`` by default), each with a ``.meta.json`` record.  Timings
are best of 3 on one core (BLAS single-threaded, the kernels are serial); print
``/proc/loadavg`` beside them.

Cases: ``gs.continuum_optimum(lam).control`` (SegmentControls: edge layers of width ~lambda^-1/2,
f1 ~ lambda^(1/4) at the edges, u1 jumping across the seam) at lambda = 0, 1e2, 1e3, 1e4, 1e5,
1e6, at
eps = 0.1 (the full model differs from eps^2 P2 by at most 4e-4 there, so the grid is what is
measured).

1. **Reference.**  ``<V>`` on the default grid's cell family refined 2x and 4x at twice the
   default steps, Richardson-extrapolated in the cell width (second order: the correction is
   printed), and the time check: 8x the default steps against 2x on the 4x cells.
2. **Time against error.**  :func:`gaitsearch.full_model.default_grid` at ``tol`` = 1e-3,
   1e-4 (the default), 1e-5: error against the reference and time of one periodic-state solve
   (period map iterated to ``max |Phi(v) - v| <= 1e-9 eps^2``); and scipy's ``solve_ivp``
   (Radau, BDF; sparse analytic Jacobian) on the same semi-discretisation (the graded
   finite volumes at the default cells: tridiagonal plus the two columns of V, the one whose
   grid error is below 1e-4 at 634 cells, so the best found for it), period map iterated from
   rho = rho_tilde until ``max |Phi(r) - r| <= max(1e-7 eps^2, 10 atol)``, at a ladder of rtol
   (``atol = rtol eps``), with <V> either integrated as one more component ``dQ/dt = V``
   (under the solver's error control: the better of the two) or sampled, the mean of V at the
   default steps' points from the dense output (V is a difference quotient across the seam
   cells, of width 2e-5 at lambda = 1e6, so the interpolation's error is amplified there).
3. **eps -> 0.**  ``<V>/(eps^2 P2)`` at eps = 0.025 .. 0.4 on the default grid, P2 the control's
   own (segment forms, exact): the correction ``c`` in ``1 + c eps^2`` from successive pairs,
   and the eps -> 0 limit ``r(eps_0) - c eps_0^2`` (its gap to 1 is the default grid's error).
"""
import argparse
import itertools
import time

import numpy as np
import pandas as pd
import scipy.sparse as sp
from scipy.integrate import solve_ivp

import gaitsearch as gs
from gaitsearch import full_model as fm
from gaitsearch.provenance import output_dir, stamp
from gaitsearch.linalg.threads import single_threaded_blas

EPS = 0.1
TOLS = [1e-3, 1e-4, 1e-5]
RTOL_LADDER = [1e-3, 1e-4, 1e-5, 1e-6]
LIMIT_EPS = [0.025, 0.05, 0.1, 0.2, 0.4]
LAMS = [0.0, 1e2, 1e3, 1e4, 1e5, 1e6]
RULE_LAMS = [0.0, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1e3, 1e4, 3e4, 1e5, 3e5, 1e6]


def best_time(fn, repeat=3):
    """``((wall, cpu), result)``: the best wall-clock and process CPU seconds of ``repeat``
    calls (on a loaded machine the CPU time is the closer measure of one free core)."""
    wall, cpu, out = np.inf, np.inf, None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        wall, cpu = min(wall, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
    return (wall, cpu), out


def mean_V(ctrl, lam, eps, Nt, cells):
    return fm.periodic_state(ctrl, lam, eps, grid=(Nt, cells)).mean_V


def reference(ctrl, lam, eps):
    """``(ref, Richardson correction, time check)`` (module docstring, item 1)."""
    Nt, cells = fm.default_grid(ctrl, lam)
    c2, c4 = cells.with_cells(2 * cells.N), cells.with_cells(4 * cells.N)
    V2, V4 = mean_V(ctrl, lam, eps, 2 * Nt, c2), mean_V(ctrl, lam, eps, 2 * Nt, c4)
    ref = (4 * V4 - V2) / 3
    V4t = mean_V(ctrl, lam, eps, 8 * Nt, c4)
    return ref, abs(V4 - ref) / abs(ref), abs(V4t - V4) / abs(ref)


def augmented(sd):
    """``(rhs, jac)`` of the semi-discretisation with the quadrature ``dQ/dt = V(t, r)`` appended
    (``<V> = Q(T) / T``): V of eq. (2) depends on r through r_0 and r_{N-1} only, ``dV/dr_0 =
    -1 / (dc_{N-1} r_0)``, ``dV/dr_{N-1} = 1 / (dc_{N-1} r_{N-1})``."""
    N, dcs = sd.Ny, sd.dc[-1]

    def rhs(t, y):
        r = y[:N]
        return np.append(sd.rhs(t, r), sd.velocity(t, r))

    def jac(t, y):
        r = y[:N]
        row = sp.csr_matrix(([-1.0 / (dcs * r[0]), 1.0 / (dcs * r[N - 1])], ([0, 0], [0, N - 1])),
                            shape=(1, N))
        return sp.bmat([[sd.jac(t, r), None], [row, sp.csr_matrix((1, 1))]], format="csc")
    return rhs, jac


def scipy_periodic_state(sd, Nt, method, rtol, integrated, max_periods=60):
    """Period map by solve_ivp on the same semi-discretisation, plain iteration from r = 1;
    ``<V>`` integrated as a quadrature component (:func:`augmented`, atol ``rtol eps^2 T``) or,
    ``integrated=False``, the mean of V at the Nt step points from the dense output."""
    T, N = sd.period, sd.Ny
    t_steps = np.arange(Nt) * T / Nt
    rhs, jac = augmented(sd) if integrated else (sd.rhs, sd.jac)
    atol = np.full(N + 1 if integrated else N, rtol * sd.eps)
    if integrated:
        atol[-1] = rtol * sd.eps**2 * T
    x = np.ones(N)
    for p in range(1, max_periods + 1):
        y0 = np.append(x, 0.0) if integrated else x
        sol = solve_ivp(rhs, (0.0, T), y0, method=method, jac=jac, rtol=rtol, atol=atol,
                        dense_output=not integrated)
        if not sol.success:
            raise RuntimeError(sol.message)
        g = sol.y[:N, -1]
        if np.max(np.abs(g - x)) <= max(1e-7 * sd.eps**2, 10 * rtol * sd.eps):
            if integrated:
                return sol.y[N, -1] / T, p
            return np.mean([sd.velocity(t, sol.sol(t)) for t in t_steps]), p
        x = g
    raise RuntimeError("no periodic state")


def time_against_error(lam, ctrl, ref, quick):
    rows = []
    err = lambda v: abs(v - ref) / abs(ref)  # noqa: E731
    for tol in (TOLS[:2] if quick else TOLS):
        Nt, cells = fm.default_grid(ctrl, lam, tol)
        (seconds, cpu), sol = best_time(
            lambda: fm.periodic_state(ctrl, lam, EPS, grid=(Nt, cells)))
        rows.append(dict(lam=lam, eps=EPS, method="gaitsearch ESDIRK4", tol=tol, Nt=Nt,
                         Ny=cells.N, rtol=np.nan, seconds=seconds, cpu_seconds=cpu,
                         periods=sol.periods, rel_error=err(sol.mean_V)))
        print(f"  ESDIRK4 default_grid(tol={tol:g}) = ({Nt}, {cells.N}): {seconds:.3f} s "
              f"(CPU {cpu:.3f} s), "
              f"{sol.periods} periods, error {err(sol.mean_V):.2e}", flush=True)
    Nt, cells = fm.default_grid(ctrl, lam)
    sd = fm.SemiDiscretisation(ctrl, lam, EPS, cells)
    for method, integrated in itertools.product(("Radau", "BDF"), (True, False)):
        name = f"{method}, V {'integrated' if integrated else 'sampled'}"
        for rtol in (RTOL_LADDER[:2] if quick else RTOL_LADDER):
            try:
                (seconds, cpu), (V, periods) = best_time(
                    lambda: scipy_periodic_state(sd, Nt, method, rtol, integrated), repeat=1)
            except RuntimeError as exc:
                print(f"  solve_ivp {name} rtol {rtol:g}: {exc}")
                continue
            rows.append(dict(lam=lam, eps=EPS, method=f"solve_ivp {name}", tol=np.nan,
                             Nt=Nt, Ny=cells.N, rtol=rtol, seconds=seconds, cpu_seconds=cpu,
                             periods=periods, rel_error=err(V)))
            print(f"  solve_ivp {name} rtol {rtol:g} (cells {cells.N}): {seconds:.3f} s "
                  f"(CPU {cpu:.3f} s), "
                  f"{periods} periods, error {err(V):.2e}", flush=True)
    return rows


def eps_limit(lam, ctrl, quick):
    """``<V>/(eps^2 P2)`` against eps on the default grid (module docstring, item 3)."""
    P2 = ctrl.values()["P2"]
    eps = np.array(LIMIT_EPS[1:4] if quick else LIMIT_EPS)
    r = np.array([fm.periodic_state(ctrl, lam, e).P2_estimate / P2 for e in eps])
    c = np.diff(r) / np.diff(eps**2)
    limit = r[0] - c[0] * eps[0] ** 2
    print(f"  eps -> 0: <V>/(eps^2 P2) = {np.array2string(r, precision=7)} at eps "
          f"{eps.tolist()}; c (pairs) = {np.array2string(c, precision=5)}; limit 1 "
          f"{limit - 1:+.2e}", flush=True)
    return dict(lam=lam, P2=P2, c=c[0], c_next=c[1], limit_minus_1=limit - 1,
                **{f"ratio_eps_{e:g}": v for e, v in zip(eps, r)})


def rule_table():
    """The default grid's error and time check at RULE_LAMS (eps = 0.1)."""
    rows = []
    for lam in RULE_LAMS:
        ctrl = gs.continuum_optimum(lam).control
        Nt, cells = fm.default_grid(ctrl, lam)
        ref, rich, terr = reference(ctrl, lam, EPS)
        (seconds, cpu), V = best_time(lambda: mean_V(ctrl, lam, EPS, Nt, cells), repeat=1)
        rows.append(dict(lam=lam, Nt=Nt, Ny=cells.N, ell=cells.ell, rel_error=abs(V - ref)
                         / abs(ref), richardson=rich, time_check=terr, seconds=seconds,
                         cpu_seconds=cpu))
        print(f"  rule lam = {lam:g}: ({Nt}, {cells!r}): error {rows[-1]['rel_error']:.2e} "
              f"(Richardson {rich:.1e}, time check {terr:.1e}), {seconds:.3f} s (CPU "
              f"{cpu:.3f} s)", flush=True)
    return pd.DataFrame(rows)


@single_threaded_blas
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="lambda = 1e6 only, short ladders")
    ap.add_argument("--rule", action="store_true", help="also the default grid at 13 lambdas")
    args = ap.parse_args(argv)
    with open("/proc/loadavg") as f:
        print("load:", f.read().strip())
    fm.periodic_state(gs.limits.travelling_wave(), 0.0, 0.1, grid=(8, 16))   # compile / load
    rows, limits = [], []
    for lam in ([1e6] if args.quick else LAMS):
        ctrl = gs.continuum_optimum(lam).control
        Nt, cells = fm.default_grid(ctrl, lam)
        t0 = time.perf_counter()
        ref, rich, terr = reference(ctrl, lam, EPS)
        print(f"continuum optimum, lam = {lam:g}, eps = {EPS:g}, default grid ({Nt}, {cells!r}):"
              f" reference <V>/eps^2 = {ref / EPS**2:.8f} (Richardson correction {rich:.1e}, "
              f"time check {terr:.1e}; {time.perf_counter() - t0:.0f} s)", flush=True)
        rows += time_against_error(lam, ctrl, ref, args.quick)
        limits.append(eps_limit(lam, ctrl, args.quick))
    tables = {"bench_full_model_continuum.csv": pd.DataFrame(rows),
              "bench_full_model_continuum_limits.csv": pd.DataFrame(limits)}
    if args.rule:
        tables["bench_full_model_continuum_rule.csv"] = rule_table()
    with open("/proc/loadavg") as f:
        print("load:", f.read().strip())
    out = output_dir()
    out.mkdir(parents=True, exist_ok=True)
    params = dict(eps=EPS, tols=TOLS, rtol_ladder=RTOL_LADDER, limit_eps=LIMIT_EPS,
                  quick=args.quick, rule=args.rule)
    with pd.option_context("display.width", 160):
        for name, df in tables.items():
            print(df.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
            print("wrote", stamp(df, out / name, script=__file__, params=params))


if __name__ == "__main__":
    main()
