"""The full-model optima of the finite-amplitude study checked by a second discretisation.

Every optimum of ``data/full_model_optimum_controls.json`` (edge-layer gaits: SegmentControls
at lambda = 1e2 .. 1e6) is evaluated by the package's full model on its default grid (what the
study's table holds) and by the independent spectral-element reference of
``tests/full_model_reference.py`` (Chebyshev collocation in log density on elements at the
control's knots, scipy Radau; it shares no code with :mod:`gaitsearch.full_model`).  Per gait:
both ``<V>`` and costs, their relative differences, whether the package is within its
default tolerance (1e-4 relative, :mod:`gaitsearch.full_model.periodic`) and whether the
difference is within the solver's own ``error_estimate``.

Convergence (``--orders``, at lambda = 1e4 and 1e6, eps = 1): the package at degrees p = 4 ..
14 on its elements (time points fixed at twice the default level's, so that the degree's
error shows) and at Nt = 5 .. 41 time points (degree 16), the reference at degrees n = 8 .. 16,
each against the reference at its finest (degree 20, rtol 1e-10).  All three converge exponentially (the error
against p, Nt or n).

The optima are checked on ``--workers`` processes.  Writes
``full_model_optimum_reference.csv`` and (``--orders``) ``full_model_optimum_reference_orders.csv``
to the output folder (results/ by default, data/ with ``--write-data``).  Run: ``python
benchmarks/check_full_model_optimum.py [--orders] [--write-data] [--workers N] [--controls
PATH] [--orders-only]``.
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
from gaitsearch.provenance import output_dir, stamp
from gaitsearch.weak.segment.control import SegmentControl

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
import full_model_reference as ref  # noqa: E402

REF_N, REF_RTOL = 12, 1e-9
DEFAULT_TOL = 1e-4
ORDER_CASES = ((1e4, 1.0), (1e6, 1.0))
ORDER_PKG_DEGREES = (4, 6, 8, 10, 12, 14)
ORDER_TIMES = (5, 9, 13, 17, 25, 41)
ORDER_DEGREES = (8, 12, 16)
FINEST_N = 20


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
                grid=f"{pkg.grid[0]}x{pkg.mesh.p}", ref_degree=REF_N, ref_rtol=REF_RTOL,
                cpu_package_s=c1 - c0, cpu_reference_s=c2 - c1)


def _check_job(item):
    (lam, eps), ctrl = item
    return check(ctrl, lam, eps)


def orders(ctrl, lam, eps):
    rows = []
    finest = ref.periodic_state(ctrl, lam, eps, n=FINEST_N, rtol=REF_RTOL / 10)
    Nt0 = fm.periodic_state(ctrl, lam, eps).grid[0]
    for p in ORDER_PKG_DEGREES:
        sol = fm.periodic_state(ctrl, lam, eps, grid=(2 * Nt0 + 1, p))
        rows.append(dict(lam=lam, eps=eps, method="package degree", size=p,
                         V_rel_err=sol.mean_V / finest.mean_V - 1,
                         cost_rel_err=sol.cost / finest.cost - 1))
    for Nt in ORDER_TIMES:
        sol = fm.periodic_state(ctrl, lam, eps, grid=(Nt, 16))
        rows.append(dict(lam=lam, eps=eps, method="package time points", size=Nt,
                         V_rel_err=sol.mean_V / finest.mean_V - 1,
                         cost_rel_err=sol.cost / finest.cost - 1))
    for n in ORDER_DEGREES:
        st = ref.periodic_state(ctrl, lam, eps, n=n, rtol=REF_RTOL)
        rows.append(dict(lam=lam, eps=eps, method="reference degree", size=n,
                         V_rel_err=st.mean_V / finest.mean_V - 1,
                         cost_rel_err=st.cost / finest.cost - 1))
    return pd.DataFrame(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controls", default=str(ROOT / "data" / "full_model_optimum_controls.json"))
    ap.add_argument("--orders", action="store_true", help="also the convergence table")
    ap.add_argument("--orders-only", action="store_true",
                    help="the convergence table only (the optima's table is left as it is)")
    ap.add_argument("--write-data", action="store_true", help="write into data/")
    ap.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    args = ap.parse_args(argv)
    controls = load_controls(args.controls)
    out = ROOT / "data" if args.write_data else output_dir()
    out.mkdir(exist_ok=True)
    params = dict(controls=Path(args.controls).name, ref_degree=REF_N, ref_rtol=REF_RTOL,
                  default_tol=DEFAULT_TOL)
    paths = []
    if not args.orders_only:
        paths.append(check_table(controls, args, out, params))
    if args.orders or args.orders_only:
        tables = [orders(controls[key], *key) for key in ORDER_CASES if key in controls]
        t = pd.concat(tables, ignore_index=True)
        print(t.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
        paths.append(stamp(t, out / "full_model_optimum_reference_orders.csv", script=__file__,
                           params=dict(params, degrees=ORDER_PKG_DEGREES, time_points=ORDER_TIMES,
                                       ref_degrees=ORDER_DEGREES, finest_degree=FINEST_N)))
    print("wrote", *paths)


def check_table(controls, args, out, params):
    """Every optimum against the reference (on ``args.workers`` processes); its table's path."""
    with ProcessPoolExecutor(max(1, args.workers)) as pool:
        rows = []
        for r in pool.map(_check_job, sorted(controls.items(), key=lambda kv: kv[0])):
            rows.append(r)
            print(f"lambda = {r['lam']:g}, eps = {r['eps']:g}: <V> {r['V_rel_diff']:+.2e}, cost "
                  f"{r['cost_rel_diff']:+.2e} against the reference ({r['cpu_reference_s']:.1f} s)",
                  flush=True)
    return stamp(pd.DataFrame(rows), out / "full_model_optimum_reference.csv",
                 script=__file__, params=params)


if __name__ == "__main__":
    main()
