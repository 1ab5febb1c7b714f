"""The full-model optima of the finite-amplitude study checked by a second discretisation.

Every optimum of ``data/full_model_optimum_controls.json`` (edge-layer gaits: SegmentControls
at lambda = 1e2 .. 1e6) is evaluated by the package's full model on its default grid (what the
study's table holds) and by the independent spectral-element reference of
``tests/full_model_reference.py`` (Chebyshev collocation in log density on elements at the
control's knots, scipy Radau; it shares no code with :mod:`gaitsearch.full_model`).  Per gait:
both ``<V>`` and costs, their relative differences, whether the package is within its
default tolerance (1e-4 relative, :mod:`gaitsearch.full_model.resolution`) and, where the
solver returns an error estimate (``error_estimate``), whether the difference is within it.

Orders (``--orders``, at lambda = 1e4 and 1e6, eps = 1): the package on its graded cells at
N = 320 .. 2560 (steps fixed at 4 times the default, so that the cells' error shows) against
the reference's finest run (degree 20, rtol 1e-10); the package on its default cells with 1, 2
and 4 times the default steps against 8 times (the time stepper's own convergence on those
cells); the reference at degrees n = 6 .. 16 against its finest run.  The observed order of the
package's two is the slope of log error against log N (or log steps); the reference's
convergence is exponential in n (its errors are listed).

The optima are checked on ``--workers`` processes.  Writes
``full_model_optimum_reference.csv`` and (``--orders``) ``full_model_optimum_reference_orders.csv``
to the output folder (results/ by default, data/ with ``--write-data``).  Run: ``python
benchmarks/check_full_model_optimum.py [--orders] [--write-data] [--workers N] [--controls
PATH]``.
"""
import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

from gaitsearch import full_model as fm
from gaitsearch.full_model.grid import graded
from gaitsearch.provenance import output_dir, stamp
from gaitsearch.weak.segment.control import SegmentControl

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
import full_model_reference as ref  # noqa: E402

REF_N, REF_RTOL = 12, 1e-9
DEFAULT_TOL = 1e-4
ORDER_CASES = ((1e4, 1.0), (1e6, 1.0))
ORDER_CELLS = (320, 640, 1280, 2560)
ORDER_DEGREES = (6, 8, 10, 12, 16)
FINEST_N, FINEST_RTOL = 20, 1e-10


def load_controls(path):
    raw = json.loads(Path(path).read_text())
    out = {}
    for key, d in raw.items():
        lam, eps = (float(v) for v in key.split())
        out[(lam, eps)] = _control(d)
    return out


def _control(d):
    from gaitsearch.weak.segment.forms import SegmentDiscretisation
    D = SegmentDiscretisation(np.array(d["dnodes"]), int(d["p"]))
    return SegmentControl(D, d["lam"], d["omega"], np.array(d["re"]) + 1j * np.array(d["im"]))


def check(ctrl, lam, eps):
    c0 = time.process_time()
    pkg = fm.periodic_state(ctrl, lam, eps)
    c1 = time.process_time()
    st = ref.periodic_state(ctrl, lam, eps, n=REF_N, rtol=REF_RTOL)
    c2 = time.process_time()
    dV = pkg.mean_V / st.mean_V - 1
    dC = pkg.cost / st.cost - 1
    est = getattr(pkg, "error_estimate", None)      # where the solver states one
    return dict(lam=lam, eps=eps, V_eps2=pkg.mean_V / eps**2, V_eps2_ref=st.mean_V / eps**2,
                V_rel_diff=dV, cost_eps2=pkg.cost / eps**2, cost_eps2_ref=st.cost / eps**2,
                cost_rel_diff=dC, within_default_tol=bool(max(abs(dV), abs(dC)) <= DEFAULT_TOL),
                error_estimate=est,
                within_estimate=None if est is None else bool(abs(dV) <= est),
                grid=f"{pkg.grid[0]}x{pkg.grid[1]}", ref_degree=REF_N, ref_rtol=REF_RTOL,
                cpu_package_s=c1 - c0, cpu_reference_s=c2 - c1)


def _check_job(item):
    (lam, eps), ctrl = item
    return check(ctrl, lam, eps)


def orders(ctrl, lam, eps):
    rows = []
    finest = ref.periodic_state(ctrl, lam, eps, n=FINEST_N, rtol=FINEST_RTOL)
    base = fm.periodic_state(ctrl, lam, eps)
    Nt0, cells0 = base.grid[0], base.cells
    for N in ORDER_CELLS:
        sol = fm.periodic_state(ctrl, lam, eps, grid=(4 * Nt0, graded(N, cells0.ell, cells0.A)))
        rows.append(dict(lam=lam, eps=eps, method="package cells", size=N,
                         V_rel_err=sol.mean_V / finest.mean_V - 1,
                         cost_rel_err=sol.cost / finest.cost - 1))
    fine_steps = fm.periodic_state(ctrl, lam, eps, grid=(8 * Nt0, cells0))
    for f in (1, 2, 4):
        sol = fm.periodic_state(ctrl, lam, eps, grid=(f * Nt0, cells0))
        rows.append(dict(lam=lam, eps=eps, method="package steps", size=f * Nt0,
                         V_rel_err=sol.mean_V / fine_steps.mean_V - 1,
                         cost_rel_err=sol.cost / fine_steps.cost - 1))
    for n in ORDER_DEGREES:
        st = ref.periodic_state(ctrl, lam, eps, n=n, rtol=REF_RTOL)
        rows.append(dict(lam=lam, eps=eps, method="reference degree", size=n,
                         V_rel_err=st.mean_V / finest.mean_V - 1,
                         cost_rel_err=st.cost / finest.cost - 1))
    table = pd.DataFrame(rows)
    for method, g in table.groupby("method"):
        if method == "reference degree":
            continue
        err = np.abs(g.V_rel_err.to_numpy())
        slope = -np.polyfit(np.log(g["size"]), np.log(err), 1)[0] if np.all(err > 0) else None
        table.loc[g.index, "observed_order_V"] = slope
    return table


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controls", default=str(ROOT / "data" / "full_model_optimum_controls.json"))
    ap.add_argument("--orders", action="store_true", help="also the observed orders")
    ap.add_argument("--write-data", action="store_true", help="write into data/")
    ap.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    args = ap.parse_args(argv)
    controls = load_controls(args.controls)
    out = ROOT / "data" if args.write_data else output_dir()
    out.mkdir(exist_ok=True)
    with ProcessPoolExecutor(max(1, args.workers)) as pool:
        rows = []
        for r in pool.map(_check_job, sorted(controls.items(), key=lambda kv: kv[0])):
            rows.append(r)
            print(f"lambda = {r['lam']:g}, eps = {r['eps']:g}: <V> {r['V_rel_diff']:+.2e}, cost "
                  f"{r['cost_rel_diff']:+.2e} against the reference ({r['cpu_reference_s']:.1f} s)",
                  flush=True)
    params = dict(controls=Path(args.controls).name, ref_degree=REF_N, ref_rtol=REF_RTOL,
                  default_tol=DEFAULT_TOL)
    paths = [stamp(pd.DataFrame(rows), out / "full_model_optimum_reference.csv",
                   script=__file__, params=params)]
    if args.orders:
        tables = [orders(controls[key], *key) for key in ORDER_CASES if key in controls]
        t = pd.concat(tables, ignore_index=True)
        print(t.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
        paths.append(stamp(t, out / "full_model_optimum_reference_orders.csv", script=__file__,
                           params=dict(params, cells=ORDER_CELLS, degrees=ORDER_DEGREES)))
    print("wrote", *paths)


if __name__ == "__main__":
    main()
