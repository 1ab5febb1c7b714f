"""The full-model optima of the finite-amplitude study checked by a second discretisation.

Every converged optimum of ``data/full_model_optimum.csv`` (edge-layer gaits: SegmentControls at
lambda = 1e2 .. 1e6, their controls in ``full_model_optimum_controls.json``) is evaluated by the
independent reference of ``tests/full_model_reference.py`` (strong-form Chebyshev collocation
in log density on elements at the control's knots, scipy Radau in time; it shares no code with
:mod:`gaitsearch.full_model`).  Per optimum: the study's ``<V>/eps^2`` and ``C/eps^2`` (the
spectral-element solver of :mod:`gaitsearch.full_model.periodic` on the optimiser's grid),
the reference's, their relative differences, whether they are within the solver's default
tolerance (``tol`` = 1e-4 relative) and within the optimum's own ``error_estimate`` (the
relative error estimate of the tol-driven solve started from it: ``within_estimate`` says
whether both differences are at most it).  From eps = :data:`FINE_EPS` on, where the density's
range is widest, a finer reference (every element halved, degree :data:`FINE_N`) gives the
differences against it (``V_rel_diff_fine``, ``cost_rel_diff_fine``; ``within_estimate`` is
then judged against it) and the reference's own change between the two (``ref_change``).

Orders (``--orders``, at lambda = 1e4 and 1e6, eps = 1): the spectral-element solver at degrees
p = 4 .. 12 on the control's elements (time points fixed at the finest level's) and at Nt = 9 ..
41 time points (degree fixed at 14), and the reference at degrees n = 6 .. 16, each against the
reference's finest run (degree 20, rtol 1e-10).  All three converge exponentially: the table
lists the errors of <V> and of the cost, and ``rate`` is the least-squares slope of ``-ln`` of
the larger of the two against the size (per unit of degree or per time point) over the sizes
where it is above the floor of the comparison (:data:`RATE_FLOOR`).

The optima are checked on ``--workers`` processes; ``--reuse PATH`` keeps the rows of an
earlier reference table for the same optima (lambda, eps and <V>/eps^2 equal).  Writes ``full_model_optimum_reference.csv``
and (``--orders``) ``full_model_optimum_reference_orders.csv`` to the output folder (results/ by
default, data/ with ``--write-data``).  Run: ``python benchmarks/check_full_model_optimum.py
[--orders] [--write-data] [--workers N] [--table PATH] [--controls PATH]``.
"""
import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

from gaitsearch.full_model import periodic
from gaitsearch.provenance import output_dir, stamp
from gaitsearch.weak.segment.control import SegmentControl
from gaitsearch.weak.segment.forms import SegmentDiscretisation

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
import full_model_reference as ref  # noqa: E402

REF_N, REF_RTOL = 12, 1e-9
#: from this eps on (the density's range widest) each optimum is also evaluated by a finer
#: reference: every element of the control halved, degree FINE_N (the reference's own error)
FINE_EPS, FINE_N = 2.8, 16
DEFAULT_TOL = periodic.DEFAULT_TOL
ORDER_CASES = ((1e4, 1.0), (1e6, 1.0))
ORDER_DEGREES = (4, 6, 8, 10, 12)
ORDER_TIMES = (9, 13, 17, 21, 29, 41)
ORDER_FIXED_DEGREE = 14
REF_DEGREES = (6, 8, 10, 12, 16)
FINEST_N, FINEST_RTOL = 20, 1e-10
#: errors below these stay out of the rates' fit: the package's against the finest reference
#: (the two agree to ~1e-12 there), the reference's ladder at its own rtol
RATE_FLOOR = {"package degree": 1e-11, "package time points": 1e-11,
              "reference degree": 10 * REF_RTOL}


def load_controls(path):
    return {tuple(float(v) for v in key.split()): _control(d)
            for key, d in json.loads(Path(path).read_text()).items()}


def _control(d):
    D = SegmentDiscretisation(np.array(d["dnodes"]), int(d["p"]))
    return SegmentControl(D, d["lam"], d["omega"], np.array(d["re"]) + 1j * np.array(d["im"]))


def check(job):
    """One optimum against the reference: its row (module docstring)."""
    row, ctrl = job
    lam, eps = row["lam"], row["eps"]
    c0 = time.process_time()
    st = ref.periodic_state(ctrl, lam, eps, n=REF_N, rtol=REF_RTOL)
    V_ref, C_ref = st.mean_V / eps**2, st.cost / eps**2
    dV, dC = row["V_eps2"] / V_ref - 1, row["cost"] / C_ref - 1
    est = row.get("error_estimate")
    est = None if est is None or not np.isfinite(est) else float(est)
    fine = {}
    if eps >= FINE_EPS:
        dn = np.asarray(ctrl.disc.dnodes, dtype=float)
        halved = np.sort(np.r_[dn, 0.5 * (dn[:-1] + dn[1:])])
        f = ref.periodic_state(ctrl, lam, eps, n=FINE_N, rtol=REF_RTOL, dnodes=halved)
        fV, fC = f.mean_V / eps**2, f.cost / eps**2
        fine = dict(V_rel_diff_fine=row["V_eps2"] / fV - 1,
                    cost_rel_diff_fine=row["cost"] / fC - 1,
                    ref_change=max(abs(fV / V_ref - 1), abs(fC / C_ref - 1)))
    return dict(lam=lam, eps=eps, ladder=row.get("ladder", "ladder"), V_eps2=row["V_eps2"],
                V_eps2_ref=V_ref, V_rel_diff=dV, cost_eps2=row["cost"], cost_eps2_ref=C_ref,
                cost_rel_diff=dC, within_default_tol=bool(max(abs(dV), abs(dC)) <= DEFAULT_TOL),
                error_estimate=est,
                within_estimate=None if est is None else bool(max(abs(dV), abs(dC)) <= est),
                grid=f"{int(row['Nt'])}x{int(row['degree'])}", ref_degree=REF_N,
                ref_rtol=REF_RTOL, **fine, cpu_reference_s=time.process_time() - c0)


def _judged(row):
    """``within_estimate`` of a row against its best reference: the finer one where it was
    run (module docstring), else the degree-REF_N one."""
    row = dict(row)
    est = row.get("error_estimate")
    if est is None or not np.isfinite(est):
        return row
    fine = row.get("V_rel_diff_fine")
    dV, dC = ((row["V_rel_diff"], row["cost_rel_diff"]) if fine is None or not np.isfinite(fine)
              else (fine, row["cost_rel_diff_fine"]))
    row["within_estimate"] = bool(max(abs(dV), abs(dC)) <= est)
    return row


def orders(ctrl, lam, eps):
    """The three convergence ladders of one optimum (module docstring)."""
    finest = ref.periodic_state(ctrl, lam, eps, n=FINEST_N, rtol=FINEST_RTOL)
    top = periodic.periodic_state(ctrl, lam, eps, tol=1e-10)
    Nt_fine = top.grid[0]
    rows = []

    def add(method, size, V, C):
        rows.append(dict(lam=lam, eps=eps, method=method, size=size,
                         V_rel_err=V / finest.mean_V - 1, cost_rel_err=C / finest.cost - 1))

    for p in ORDER_DEGREES:
        sol = periodic.periodic_state(ctrl, lam, eps, grid=(Nt_fine, p), start=top)
        add("package degree", p, sol.mean_V, sol.cost)
    for Nt in ORDER_TIMES:
        sol = periodic.periodic_state(ctrl, lam, eps, grid=(Nt, ORDER_FIXED_DEGREE), start=top)
        add("package time points", Nt, sol.mean_V, sol.cost)
    for n in REF_DEGREES:
        st = ref.periodic_state(ctrl, lam, eps, n=n, rtol=REF_RTOL)
        add("reference degree", n, st.mean_V, st.cost)
    table = pd.DataFrame(rows)
    for method, g in table.groupby("method"):
        err = np.maximum(np.abs(g.V_rel_err.to_numpy()), np.abs(g.cost_rel_err.to_numpy()))
        keep = err > RATE_FLOOR[method]
        table.loc[g.index, "rate"] = (
            -np.polyfit(g["size"].to_numpy()[keep], np.log(err[keep]), 1)[0]
            if keep.sum() >= 2 else None)
    return table


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--table", default=str(ROOT / "data" / "full_model_optimum.csv"))
    ap.add_argument("--controls", default=None,
                    help="the optima's controls (default: beside --table)")
    ap.add_argument("--orders", action="store_true", help="also the convergence ladders")
    ap.add_argument("--write-data", action="store_true", help="write into data/")
    ap.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    ap.add_argument("--reuse", default=None,
                    help="a reference table of an earlier run: its rows of the same optima "
                         "(lambda, eps and <V>/eps^2 equal) are kept, not recomputed")
    args = ap.parse_args(argv)
    table = pd.read_csv(args.table, comment="#")
    controls = load_controls(args.controls or Path(args.table).with_name(
        "full_model_optimum_controls.json"))
    ok = table[table.status == "converged"]
    kept = {}
    if args.reuse:
        for r in pd.read_csv(args.reuse, comment="#").to_dict("records"):
            kept[(r["lam"], r["eps"], r["V_eps2"])] = r
    rows = [kept[(r.lam, r.eps, r.V_eps2)] for r in ok.itertuples(index=False)
            if (r.lam, r.eps, r.V_eps2) in kept]
    jobs = [(r._asdict(), controls[(r.lam, r.eps)]) for r in ok.itertuples(index=False)
            if (r.lam, r.eps, r.V_eps2) not in kept]
    out = ROOT / "data" if args.write_data else output_dir()
    out.mkdir(exist_ok=True)
    with ProcessPoolExecutor(max(1, args.workers)) as pool:
        for r in pool.map(check, jobs):
            rows.append(r)
            print(f"lambda = {r['lam']:g}, eps = {r['eps']:g}: <V> {r['V_rel_diff']:+.2e}, cost "
                  f"{r['cost_rel_diff']:+.2e} against the reference (estimate "
                  f"{r['error_estimate']}; {r['cpu_reference_s']:.1f} s)", flush=True)
    params = dict(table=Path(args.table).name, ref_degree=REF_N, ref_rtol=REF_RTOL,
                  fine_eps=FINE_EPS, fine_degree=FINE_N,
                  default_tol=DEFAULT_TOL, reused=len(ok) - len(jobs))
    rows = sorted((_judged(r) for r in rows), key=lambda r: (r["lam"], r["eps"]))
    paths = [stamp(pd.DataFrame(rows), out / "full_model_optimum_reference.csv",
                   script=__file__, params=params)]
    if args.orders:
        t = pd.concat([orders(controls[key], *key) for key in ORDER_CASES if key in controls],
                      ignore_index=True)
        print(t.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
        paths.append(stamp(t, out / "full_model_optimum_reference_orders.csv", script=__file__,
                           params=dict(params, degrees=ORDER_DEGREES, times=ORDER_TIMES,
                                       fixed_degree=ORDER_FIXED_DEGREE,
                                       reference_degrees=REF_DEGREES, finest=FINEST_N,
                                       finest_rtol=FINEST_RTOL)))
    print("wrote", *paths)


if __name__ == "__main__":
    main()
