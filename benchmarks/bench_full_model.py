"""Accuracy and time of one periodic-state solve of the full model, against scipy's solve_ivp.

Run: ``python benchmarks/bench_full_model.py`` (about 10 minutes on one core; ``--quick``:
one case, shorter ladders); prints tables and writes ``data/bench_full_model.csv`` (time
against error) and ``data/bench_full_model_limits.csv`` (the eps -> 0 check), each with a
``.meta.json`` provenance record.

Cases: the certified optima of the Fourier basis Basis(L=64) (``gaitsearch.optimize``: edge
layers at the seam) at lambda = 1e2, 1e4, 1e6, and the travelling wave at lambda = 0, at
eps = 0.1 (where the full model differs from eps^2 P2 by ~1e-3, so that the grid, not the
amplitude, is what is measured).

1. **Reference.**  ``<V>`` on the default grid's cell family refined 2x and 4x, at twice the
   default steps, Richardson-extrapolated in the cell width (second order; the correction it
   applies is printed), and checked against 4x the default steps.
2. **Default grid.**  :func:`gaitsearch.full_model.default_grid` (``tol = 1e-4``): its error
   against the reference, its time (best of 3, one core, compiled).
3. **Time against error.**  The same cell family with 1/2 .. 2 times the default cells (as
   many as the control's modes allow), and
   scipy's ``solve_ivp`` (Radau and BDF, sparse analytic Jacobian) on the same semi-
   discretisation at the default cells (:class:`gaitsearch.full_model.SemiDiscretisation`:
   tridiagonal plus two columns; the best semi-discretisation found for it, since it is
   the one whose grid error is 1e-4), period map iterated from rho = rho_tilde until ``max
   |Phi(r) - r| <= max(1e-7 eps^2, 10 atol)``, at a ladder of rtol with ``atol = rtol eps``
   (the deviation of r from 1 is O(eps)).
4. **eps -> 0.**  ``<V>/eps^2`` at eps = 0.2, 0.1, 0.05, 0.025 on the default grid against the
   exact P2 (eq. (27), spectral): the correction ``<V>/(eps^2 P2) - 1 = c eps^p`` (p and c
   measured) and the limit's gap to P2 (the grid error of the eps -> 0 limit).

``--gradient`` instead times one gradient of <V> and the cost (the promise: at most 3
solves' time) against one periodic-state solve, in one process on one core (BLAS single
threaded), best of 5 each in process CPU time (``time.process_time``: a shared machine's load
stretches wall times, not the CPU time a computation takes): the certified weak optima of Basis(L=1) (8 coefficients), Basis(L=4)
(32) and Basis(L=8) (64) at lambda = 1e2 and 1e4, eps = 1, default grid; the adjoint
(:func:`gaitsearch.full_model.gradient`, the default) and, once, the tangent-linear reference
(``method="tangent"``).  Writes ``bench_full_model_gradient.csv`` to the output folder
(:func:`gaitsearch.provenance.output_dir`).  Run: ``python benchmarks/bench_full_model.py
--gradient`` (about 2 minutes; ``--quick``: Basis(L=1) and Basis(L=8) at lambda = 1e4, no
tangent).
"""
import argparse
import math
import time
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp

import gaitsearch as gs
from gaitsearch import full_model as fm
from gaitsearch.provenance import output_dir, stamp
from gaitsearch.linalg.threads import single_threaded_blas

OUT = Path(__file__).resolve().parents[1] / "data"
EPS = 0.1
CELL_FACTORS = [0.5, 0.82, 1.0, 1.41, 2.0]
RTOL_LADDER = [1e-3, 1e-4, 1e-5, 1e-6, 1e-7]
LIMIT_EPS = [0.2, 0.1, 0.05, 0.025]
GRADIENT_BASES = [1, 4, 8]
GRADIENT_LAMS = [1e2, 1e4]
GRADIENT_EPS = 1.0


def cases(quick):
    tw = ("travelling wave", gs.limits.travelling_wave(), 0.0)
    opt = [("Fourier L=64 optimum", gs.optimize(gs.Basis(L=64), lam).control, lam)
           for lam in ([1e6] if quick else [1e2, 1e4, 1e6])]
    return opt if quick else [tw] + opt


def family(cells, factor):
    """The default grid's cells with ``factor`` times as many (same grading)."""
    return cells.with_cells(2 * max(4, round(cells.N * factor / 2)))


def best_time(fn, repeat=3, clock=time.perf_counter):
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = clock()
        out = fn()
        best = min(best, clock() - t0)
    return best, out


def reference(ctrl, lam, eps, Nt, cells):
    """Richardson limit in the cell width at 2 Nt steps, and the time-refinement check."""
    P2x = fm.mean_velocity(ctrl, lam, eps, grid=(2 * Nt, family(cells, 2)))
    P4x = fm.mean_velocity(ctrl, lam, eps, grid=(2 * Nt, family(cells, 4)))
    ref = (4 * P4x - P2x) / 3
    P4t = fm.mean_velocity(ctrl, lam, eps, grid=(4 * Nt, family(cells, 4)))
    return ref, abs(P4x - ref) / abs(ref), abs(P4t - P4x) / abs(ref)


def scipy_periodic_state(sd, Nt, method, rtol, max_periods=60):
    """Period map by solve_ivp on the same semi-discretisation; plain iteration."""
    T = sd.period
    t_steps = np.arange(Nt) * T / Nt
    x = np.ones(sd.Ny)
    for p in range(1, max_periods + 1):
        sol = solve_ivp(sd.rhs, (0.0, T), x, method=method, jac=sd.jac, rtol=rtol,
                        atol=rtol * sd.eps, dense_output=True)
        if not sol.success:
            raise RuntimeError(sol.message)
        g = sol.y[:, -1]
        if np.max(np.abs(g - x)) <= max(1e-7 * sd.eps**2, 10 * rtol * sd.eps):
            return np.mean([sd.velocity(t, sol.sol(t)) for t in t_steps]), p
        x = g
    raise RuntimeError("no periodic state")


def time_against_error(name, ctrl, lam, ref, Nt, cells, quick):
    rows = []
    err = lambda v: abs(v - ref) / abs(ref)  # noqa: E731
    for f in (CELL_FACTORS[1:3] if quick else CELL_FACTORS):
        g = family(cells, f)
        try:
            fm.SemiDiscretisation(ctrl, lam, EPS, g)
        except ValueError:
            continue                                # too few cells for the control's modes
        seconds, sol = best_time(lambda: fm.periodic_state(ctrl, lam, EPS, grid=(Nt, g)))
        rows.append(dict(case=name, lam=lam, eps=EPS, method="gaitsearch ESDIRK4", Nt=Nt, Ny=g.N,
                         rtol=np.nan, seconds=seconds, periods=sol.periods,
                         rel_error=err(sol.mean_V), default=(f == 1.0)))
        print(f"  ESDIRK4 ({Nt}, {g.N}{' default' if f == 1.0 else ''}): {seconds:.3f} s, "
              f"{sol.periods} periods, error {err(sol.mean_V):.2e}", flush=True)
    sd = fm.SemiDiscretisation(ctrl, lam, EPS, cells)
    for method in ("Radau", "BDF"):
        for rtol in (RTOL_LADDER[:3] if quick else RTOL_LADDER):
            try:
                seconds, (V, periods) = best_time(
                    lambda: scipy_periodic_state(sd, Nt, method, rtol), repeat=1)
            except RuntimeError as exc:
                print(f"  solve_ivp {method} rtol {rtol:g}: {exc}")
                continue
            rows.append(dict(case=name, lam=lam, eps=EPS, method=f"solve_ivp {method}", Nt=Nt,
                             Ny=cells.N, rtol=rtol, seconds=seconds, periods=periods,
                             rel_error=err(V), default=False))
            print(f"  solve_ivp {method} rtol {rtol:g} (cells {cells.N}): {seconds:.3f} s, "
                  f"{periods} periods, error {err(V):.2e}", flush=True)
    return rows


def eps_limit(name, ctrl, lam):
    """<V>/eps^2 against the exact P2 as eps -> 0 on the default grid."""
    P2 = gs.evaluate(ctrl, lam).P2
    ratio = np.array([fm.periodic_state(ctrl, lam, e).P2_estimate / P2 - 1 for e in LIMIT_EPS])
    tiny = fm.periodic_state(ctrl, lam, 1e-3).P2_estimate / P2 - 1      # the grid error
    dev = ratio - tiny
    p = math.log(abs(dev[1] / dev[3])) / math.log(LIMIT_EPS[1] / LIMIT_EPS[3])
    c = dev[3] / LIMIT_EPS[3] ** p
    print(f"  eps -> 0: <V>/(eps^2 P2) - 1 = {np.array2string(ratio, precision=3)} at eps "
          f"{LIMIT_EPS}; at eps = 1e-3 (grid error) {tiny:+.2e}; correction {c:+.4f} eps^{p:.3f}",
          flush=True)
    return dict(case=name, lam=lam, P2=P2, **{f"dev_eps_{e:g}": d for e, d in zip(LIMIT_EPS,
                                                                                 ratio)},
                grid_error_eps0=tiny, order=p, coefficient=c)


def gradient_benchmark(quick):
    """Gradient time over solve time (module docstring, ``--gradient``)."""
    rows = []
    cases = ([(L, lam) for L in (1, 8) for lam in GRADIENT_LAMS[1:]] if quick else
             [(L, lam) for L in GRADIENT_BASES for lam in GRADIENT_LAMS])
    for L, lam in cases:
        ctrl = gs.optimize(gs.Basis(L=L), lam).control
        fm.gradient(ctrl, lam, GRADIENT_EPS)                     # compile, warm the caches
        cpu = time.process_time
        solve, sol = best_time(lambda: fm.periodic_state(ctrl, lam, GRADIENT_EPS), 5, cpu)
        adj, S = best_time(lambda: fm.gradient(ctrl, lam, GRADIENT_EPS), 5, cpu)
        tan, T = (np.nan, None) if quick else best_time(
            lambda: fm.gradient(ctrl, lam, GRADIENT_EPS, method="tangent"), 1, cpu)
        agree = np.nan if T is None else float(
            np.abs(S.grad_V - T.grad_V).max() / np.abs(T.grad_V).max())
        rows.append(dict(basis=f"Basis(L={L})", coefficients=ctrl.basis.size, lam=lam,
                         eps=GRADIENT_EPS, Nt=sol.grid[0], Ny=sol.grid[1], periods=sol.periods,
                         solve_s=solve, adjoint_s=adj, adjoint_sweeps=S.periods,
                         adjoint_ratio=adj / solve, tangent_s=tan, tangent_ratio=tan / solve,
                         adjoint_vs_tangent=agree, load=open("/proc/loadavg").read().split()[0]))
        print(f"  {ctrl.basis.size:3d} coefficients, lam = {lam:g}, grid {sol.grid}: solve "
              f"{solve:.3f} s ({sol.periods} periods), adjoint gradient {adj:.3f} s "
              f"({adj / solve:.2f} solves, {S.periods} sweeps), tangent {tan:.2f} s "
              f"({tan / solve:.1f} solves); adjoint vs tangent {agree:.1e}; load "
              f"{rows[-1]['load']}", flush=True)
    return pd.DataFrame(rows)


@single_threaded_blas
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one case, short ladders")
    ap.add_argument("--gradient", action="store_true",
                    help="time the gradient against the solve instead")
    args = ap.parse_args(argv)
    if args.gradient:
        print(f"load {open('/proc/loadavg').read().strip()}")
        table = gradient_benchmark(args.quick)
        with pd.option_context("display.width", 200):
            print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
        out = output_dir()
        out.mkdir(parents=True, exist_ok=True)
        print("wrote", stamp(table, out / "bench_full_model_gradient.csv", script=__file__,
                             params=dict(bases=GRADIENT_BASES, lams=GRADIENT_LAMS,
                                         eps=GRADIENT_EPS, quick=args.quick)))
        return
    rows, limits = [], []
    fm.periodic_state(gs.limits.travelling_wave(), 0.0, 0.1, grid=(8, 16))   # compile / load
    for name, ctrl, lam in cases(args.quick):
        Nt, cells = fm.default_grid(ctrl, lam)
        t0 = time.perf_counter()
        ref, rich, terr = reference(ctrl, lam, EPS, Nt, cells)
        print(f"{name}, lam = {lam:g}, eps = {EPS:g}, default grid ({Nt}, {cells!r}): "
              f"reference <V>/eps^2 = {ref / EPS**2:.8f} (Richardson correction {rich:.1e}, "
              f"time check {terr:.1e}; {time.perf_counter() - t0:.0f} s)", flush=True)
        rows += time_against_error(name, ctrl, lam, ref, Nt, cells, args.quick)
        limits.append(eps_limit(name, ctrl, lam))
    table, lim = pd.DataFrame(rows), pd.DataFrame(limits)
    with pd.option_context("display.width", 160):
        print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
        print(lim.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    OUT.mkdir(exist_ok=True)
    params = dict(eps=EPS, cell_factors=CELL_FACTORS, rtol_ladder=RTOL_LADDER,
                  limit_eps=LIMIT_EPS, quick=args.quick)
    for df, fname in ((table, "bench_full_model.csv"), (lim, "bench_full_model_limits.csv")):
        print("wrote", stamp(df, OUT / fname, script=__file__, params=params))


if __name__ == "__main__":
    main()
