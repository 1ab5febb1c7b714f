"""Steps against error of the full model's two time steppers at its periodic states: SDIRK4
(:data:`gaitsearch.full_model.SDIRK4_A`, stage order 1) and ESDIRK4
(:data:`gaitsearch.full_model.semidiscrete.ESDIRK4_A`, Kennedy & Carpenter's ARK4(3)6L[2]SA
implicit part: explicit first stage, stage order 2), both order 4, L-stable, stiffly accurate.

Run: ``python benchmarks/bench_full_model_stepper.py`` (about 5 minutes on one core;
``--quick``: the continuum optima at lambda = 0 and 1e4 only, n <= 192); prints the tables and
writes ``bench_full_model_stepper.csv`` (one row per case, stepper and n) and
``bench_full_model_stepper_summary.csv`` (steps and CPU time at equal error) into
:func:`gaitsearch.provenance.output_dir` (``results/`` by default), each with a ``.meta.json``
record.  Timings are process CPU seconds (one core, BLAS single-threaded, the kernels serial),
best of 3, the two steppers interleaved in one process; ``/proc/loadavg`` is printed beside.

Cases (the gaits of ``bench_full_model.py`` and ``bench_full_model_continuum.py``), eps = 0.1:
``gs.continuum_optimum(lam).control`` at lambda = 0, 1, 10, 1e2, 1e3, 1e4, 1e5, 1e6 (the steps
rule is fitted over all of them), the certified optima of
Basis(L=64) at 1e2, 1e4, 1e6 and the travelling wave at 0, each on its default cells
(:func:`gaitsearch.full_model.resolution.default_cells`, 634 of them), so that only the time
discretisation of the semi-discrete eq. (1) differs.

Measured, per case: ``<V>`` (eq. (24)) and the cost C (eq. (18), :meth:`SemiDiscretisation.cost`)
of the periodic state on n = 12 .. 384 steps per harmonic, by each stepper, against the
reference: ESDIRK4 on REF_STEPS = 3072 steps per harmonic (checked against SDIRK4 on the same
steps and ESDIRK4 on half of them: both differences printed, the reference's error bound);
the observed orders ``log2(err(n) / err(2 n))``; the CPU time of one period map at the periodic
state; and, by log-log interpolation in the ladder, the steps and the CPU time per period each
stepper needs for a relative error of ``TARGET = 5e-5`` in <V> (half the default tolerance
``resolution.DEFAULT_TOL``, the time error's share).

``--rule`` instead measures ESDIRK4 alone on the gaits the steps rule of
:mod:`gaitsearch.full_model.resolution` is fitted to (module docstring there, "Steps"): the
continuum optima at eps = 0.1 and 1, the certified optima of Basis(L=8) at eps = 1 and of
Basis(L=4, K=2) at eps = 0.5, at the eight lambdas above, on the same ladder and reference;
it prints the envelope constants of the error model ``E(n) = C_4 / n**4 + min(C_MID x**1.5,
C_STIFF) / (n**2 s)`` (``s = lam T``, ``x = s / n``, the larger of the errors of <V> and C;
:func:`fit_rule`) and writes ``bench_full_model_stepper_rule.csv``.
Run: ``python benchmarks/bench_full_model_stepper.py --rule`` (about 5 minutes).
"""
import argparse
import time

import numpy as np
import pandas as pd

import gaitsearch as gs
from gaitsearch import full_model as fm
from gaitsearch.full_model import drive
from gaitsearch.full_model.resolution import default_cells
from gaitsearch.full_model.semidiscrete import ESDIRK4_A, SDIRK4_A
from gaitsearch.provenance import output_dir, stamp
from gaitsearch.linalg.threads import single_threaded_blas

EPS = 0.1
LADDER = [12, 24, 48, 96, 192, 384]
REF_STEPS = 3072
TARGET = 5e-5
STEPPERS = {"SDIRK4": SDIRK4_A, "ESDIRK4": ESDIRK4_A}
CONTINUUM_LAMS = [0.0, 1.0, 10.0, 1e2, 1e3, 1e4, 1e5, 1e6]
FOURIER_LAMS = [1e2, 1e4, 1e6]
MID_POWER = 1.5                   # the exponent of x in the error model's middle range
STIFF_FROM = 12.0                 # x above which the model's stiff term is the constant


def rule_cases():
    """``(name, control, lambda, eps)`` of the steps rule's fit (module docstring, --rule)."""
    out = []
    for lam in CONTINUUM_LAMS:
        cont = gs.continuum_optimum(lam).control
        out += [("continuum", cont, lam, 0.1), ("continuum", cont, lam, 1.0),
                ("Basis(L=8)", gs.optimize(gs.Basis(L=8), lam).control, lam, 1.0),
                ("Basis(L=4, K=2)", gs.optimize(gs.Basis(L=4, K=2), lam).control, lam, 0.5)]
    return out


def cases(quick):
    """``(name, control, lambda)`` for the module docstring's cases."""
    out = [("continuum", gs.continuum_optimum(lam).control, lam)
           for lam in ([0.0, 1e4] if quick else CONTINUUM_LAMS)]
    if not quick:
        out.append(("travelling wave", gs.limits.travelling_wave(), 0.0))
        out += [("Fourier L=64", gs.optimize(gs.Basis(L=64), lam).control, lam)
                for lam in FOURIER_LAMS]
    return out


def solve(ctrl, lam, Nt, cells, A, eps=EPS):
    return fm.periodic_state(ctrl, lam, eps, grid=(Nt, cells), tableau=A)


def period_cpu(sol, A, repeat=3):
    """Best process CPU seconds of one period map from the periodic state."""
    sd = fm.SemiDiscretisation(sol.control, sol.lam, sol.eps, sol.cells)
    best = np.inf
    for _ in range(repeat):
        c0 = time.process_time()
        sd.advance(sol.deviation, sol.grid[0], tableau=A)
        best = min(best, time.process_time() - c0)
    return best


def reference(ctrl, lam, cells, K, eps=EPS):
    """``(<V>, C)`` by ESDIRK4 on REF_STEPS K steps, and the two checks (module docstring)."""
    ref = solve(ctrl, lam, REF_STEPS * K, cells, ESDIRK4_A, eps)
    half = solve(ctrl, lam, REF_STEPS * K // 2, cells, ESDIRK4_A, eps)
    sdirk = solve(ctrl, lam, REF_STEPS * K, cells, SDIRK4_A, eps)
    rel = lambda s: abs(s.mean_V - ref.mean_V) / abs(ref.mean_V)  # noqa: E731
    return ref.mean_V, ref.cost, rel(half), rel(sdirk)


def ladder(name, ctrl, lam, quick, eps=EPS, steppers=STEPPERS):
    """One row per stepper and n: errors of <V> and C, periods, CPU per period."""
    K = drive.harmonics(ctrl)
    cells = default_cells(ctrl, lam)
    t0 = time.perf_counter()
    V_ref, C_ref, half, cross = reference(ctrl, lam, cells, K, eps)
    print(f"{name}, lam = {lam:g}, eps = {eps:g}, {cells.N} cells: reference <V>/eps^2 = "
          f"{V_ref / eps**2:.9f}"
          f" (ESDIRK4 at {REF_STEPS // 2}: {half:.1e} off, SDIRK4 at {REF_STEPS}: {cross:.1e} "
          f"off; {time.perf_counter() - t0:.0f} s)", flush=True)
    rows = []
    for n in (LADDER[:-1] if quick else LADDER):
        for stepper, A in steppers.items():                # interleaved in one process
            sol = solve(ctrl, lam, n * K, cells, A, eps)
            rows.append(dict(case=name, lam=lam, eps=eps, stepper=stepper, n=n, Nt=n * K,
                             Ny=cells.N, s=lam * sol.control.period,
                             err_V=abs(sol.mean_V - V_ref) / abs(V_ref),
                             err_C=abs(sol.cost - C_ref) / abs(C_ref), periods=sol.periods,
                             cpu_period=period_cpu(sol, A), ref_half=half, ref_cross=cross))
    df = pd.DataFrame(rows)
    for stepper in steppers:
        d = df[df.stepper == stepper]
        orders = np.log2(d.err_V.values[:-1] / d.err_V.values[1:])
        print(f"  {stepper:8s} err <V>: {' '.join(f'{e:.1e}' for e in d.err_V)}; orders "
              f"{' '.join(f'{p:.2f}' for p in orders)}; err C: "
              f"{' '.join(f'{e:.1e}' for e in d.err_C)}; CPU/period "
              f"{' '.join(f'{c * 1e3:.1f}' for c in d.cpu_period)} ms", flush=True)
    return df


def at_target(d, column="err_V"):
    """``(n, CPU per period)`` at relative error TARGET by log-log interpolation between the
    ladder's neighbours (the first n already below it: that n; none: NaN)."""
    n, e, c = d.n.values.astype(float), d[column].values, d.cpu_period.values
    if e[0] <= TARGET:
        return n[0], c[0]
    for k in range(len(n) - 1):
        if e[k] > TARGET >= e[k + 1]:
            w = np.log(e[k] / TARGET) / np.log(e[k] / e[k + 1])
            return (float(np.exp((1 - w) * np.log(n[k]) + w * np.log(n[k + 1]))),
                    float(np.exp((1 - w) * np.log(c[k]) + w * np.log(c[k + 1]))))
    return np.nan, np.nan


def summary(df):
    rows = []
    for (case, lam), d in df.groupby(["case", "lam"], sort=False):
        row = dict(case=case, lam=lam)
        for stepper in STEPPERS:
            n, c = at_target(d[d.stepper == stepper])
            row[f"n_{stepper}"], row[f"cpu_{stepper}"] = n, c
        row["steps_ratio"] = row["n_SDIRK4"] / row["n_ESDIRK4"]
        row["cpu_ratio"] = row["cpu_SDIRK4"] / row["cpu_ESDIRK4"]
        rows.append(row)
    return pd.DataFrame(rows)


def fit_rule(df):
    """The envelope constants of the error model (module docstring, --rule) over the rows of
    df, each error the larger of <V>'s and C's: C_4 the largest ``E n**4`` where the fourth-
    order term is the error (lam <= 1, and the coarse end n <= 24 of the stiff range x >
    STIFF_FROM, where it outgrows the stiff term); then, of what exceeds that term, ``C_MID``
    the largest ``excess n**2 s / x**1.5`` at ``x <= STIFF_FROM`` and ``C_STIFF`` the largest
    ``excess n**2 s`` beyond.  Returns ``(C_4, C_MID, C_STIFF, table)`` with the scaled values."""
    d = df.copy()
    d["err"] = np.maximum(d.err_V, d.err_C)
    d["x"] = d.s / d.n
    C4 = float((d.err * d.n**4)[(d.lam <= 1.0) | ((d.n <= 24) & (d.x > STIFF_FROM))].max())
    excess = d.err - C4 / d.n**4
    d["g"] = np.where(d.s > 0, excess * d.n**2 * d.s, np.nan)
    mid = d.x <= STIFF_FROM
    C_MID = float((d.g / d.x**MID_POWER)[mid & (d.s > 0)].max())
    C_STIFF = float(d.g[~mid].max())
    return C4, C_MID, C_STIFF, d


def main_rule(quick):
    """The --rule measurement: ESDIRK4 on the rule's gaits, and the fitted constants."""
    esdirk = {"ESDIRK4": ESDIRK4_A}
    cases_ = rule_cases()
    if quick:
        cases_ = [c for c in cases_ if c[2] in (0.0, 1e4)]
    df = pd.concat([ladder(name, ctrl, lam, quick, eps, esdirk)
                    for name, ctrl, lam, eps in cases_], ignore_index=True)
    C4, C_MID, C_STIFF, table = fit_rule(df)
    print(f"error model envelope over {len(cases_)} cases: C_4 = {C4:.3g}, C_MID = {C_MID:.3g}"
          f" (x**{MID_POWER}, x <= {STIFF_FROM:g}), C_STIFF = {C_STIFF:.3g}")
    return table


@single_threaded_blas
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two cases (lambdas), n <= 192")
    ap.add_argument("--rule", action="store_true", help="ESDIRK4 on the steps rule's gaits")
    args = ap.parse_args(argv)
    with open("/proc/loadavg") as f:
        print("load:", f.read().strip())
    for A in STEPPERS.values():                                   # compile / load
        fm.periodic_state(gs.limits.travelling_wave(), 0.0, 0.1, grid=(8, 16), tableau=A)
    if args.rule:
        tables = [("bench_full_model_stepper_rule.csv", main_rule(args.quick))]
    else:
        df = pd.concat([ladder(name, ctrl, lam, args.quick)
                        for name, ctrl, lam in cases(args.quick)], ignore_index=True)
        tables = [("bench_full_model_stepper.csv", df),
                  ("bench_full_model_stepper_summary.csv", summary(df))]
    with open("/proc/loadavg") as f:
        print("load:", f.read().strip())
    out = output_dir()
    out.mkdir(parents=True, exist_ok=True)
    params = dict(eps=EPS, ladder=LADDER, ref_steps=REF_STEPS, target=TARGET,
                  quick=args.quick, rule=args.rule)
    with pd.option_context("display.width", 200):
        for name, table in tables:
            print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
            print("wrote", stamp(table, out / name, script=__file__, params=params))


if __name__ == "__main__":
    main()
