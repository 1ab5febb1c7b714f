"""The full model's error estimate at large amplitude, checked by a second discretisation.

Gaits: the continuum optimum ``gs.continuum_optimum(lam).control`` at lambda = 1e4, eps =
4.525 and 6.4 (the top rungs of ``benchmarks/bench_full_model_amplitude.py``'s ladder, each
rung started from the one below), at lambda = 1e6, eps = 2.65 and at lambda = 1e3, eps = 9.05
(six rungs from eps = 0.5): densities from 0.08 to 460, steep in the bulk where the control's
elements are wide; at lambda = 1e3 the time resolution limits the tol = 1e-4 solve.
Each is solved by :func:`gaitsearch.full_model.periodic_state` at ``tol`` = 1e-4 (the
default) and 1e-5, and evaluated by the independent reference of
``tests/full_model_reference.py`` (strong-form Chebyshev collocation in log density, scipy
Radau in time; it shares no code with :mod:`gaitsearch.full_model`) at degrees n =
:data:`REF_RUNS` on elements between the control's knots, cut where the solver's tol = 1e-5
solution has ``log r`` spreading by more than 1/2 (twice as often as the solver cuts), the same
cuts on both halves.

Per gait and tol: the solver's ``<V>`` and cost, its ``error_estimate``, its grid and elements,
its error in time and in space apart (:func:`gaitsearch.full_model.resolution_errors`: the
change to a grid twice as fine in t, and to the degree 4 higher), the reference's finest values
and the change between its last two runs (its own accuracy), the relative differences and
whether both are within the estimate (``within_estimate``) and within tol.  Every reference run
goes to ``check_full_model_amplitude_reference.csv``.  Run: ``python benchmarks/
check_full_model_amplitude.py [--write-data]`` (about ten minutes on one core, the
reference's Radau most of it); writes both tables to results/ (data/ with ``--write-data``).
"""
import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

import gaitsearch as gs
from gaitsearch import full_model as fm
from gaitsearch.full_model.elements import mesh_for, steep_splits
from gaitsearch.provenance import output_dir, stamp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
import full_model_reference as ref  # noqa: E402

TOLS = (1e-4, 1e-5)
REF_RUNS = ((10, 1e-7), (12, 1e-8))
RHO_FLOOR, RHO_CEILING = 1e-3, 1e3


def ladder(lam, eps):
    """The rungs up to eps: the amplitude benchmark's (ratio 2^(1/2) from 0.05) at lambda =
    1e4, six geometric ones from 0.5 else."""
    if lam == 1e4:
        n = int(round(math.log(eps / 0.05) / math.log(2 ** 0.5)))
        return [0.05 * 2 ** (k / 2) for k in range(n + 1)]
    return list(np.geomspace(0.5, eps, 6))


GAITS = ((1e3, 0.05 * 2 ** 7.5), (1e4, 0.05 * 2 ** 6.5), (1e4, 6.4), (1e6, 2.65))


def solved(ctrl, lam, eps, tol):
    sol = None
    for e in ladder(lam, eps):
        sol = fm.periodic_state(ctrl, lam, e, tol=tol, start=sol, rho_floor=RHO_FLOOR,
                                rho_ceiling=RHO_CEILING)
    return sol


def reference_nodes(ctrl, lam, sol):
    """The reference's element ends (distances to the edge, both halves alike): the control's
    knots, exactly, each interval between two knots cut into ``2 m`` equal pieces, m the larger
    of the two halves' :func:`steep_splits` on ``sol`` there (twice as many as the solver
    cuts).  The knots must be ends to the last bit: the reference evaluates each element's own
    spline piece one ulp inside its ends, and an end a few ulps off a knot would take the
    neighbouring piece's S' there (the reference refuses such elements)."""
    knots = np.asarray(ctrl.disc.dnodes, dtype=float)
    m = knots.size - 1
    splits = steep_splits(sol, mesh_for(ctrl, 4, lam=lam))
    counts = 2 * np.maximum(splits[:m], splits[m:][::-1])
    inner = [knots[i] + (knots[i + 1] - knots[i]) * np.arange(1, c) / c
             for i, c in enumerate(counts)]
    return np.sort(np.r_[knots, np.concatenate(inner)])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--write-data", action="store_true")
    args = ap.parse_args(argv)
    rows, ref_rows = [], []
    for lam, eps in GAITS:
        ctrl = gs.continuum_optimum(lam).control
        sols = {tol: solved(ctrl, lam, eps, tol) for tol in TOLS}
        dnodes = reference_nodes(ctrl, lam, sols[min(TOLS)])
        runs = []
        for n, rtol in REF_RUNS:
            t = time.process_time()
            r = ref.periodic_state(ctrl, lam, eps, n=n, rtol=rtol, dnodes=dnodes)
            runs.append((n, rtol, r.mean_V, r.cost, time.process_time() - t))
            ref_rows.append(dict(lam=lam, eps=eps, n=n, rtol=rtol, mean_V=r.mean_V, cost=r.cost,
                                 periods=r.periods, elements=2 * (dnodes.size - 1),
                                 cpu_s=runs[-1][-1]))
            print(f"lambda {lam:g} eps {eps:.4g}: reference n = {n}: <V> {r.mean_V:.10g}, cost "
                  f"{r.cost:.10g} ({runs[-1][-1]:.0f} s)", flush=True)
        n, rtol, V, C, cpu = runs[-1]
        ref_change = max(abs(runs[-1][2] / runs[-2][2] - 1), abs(runs[-1][3] / runs[-2][3] - 1))
        for tol, sol in sols.items():
            eV, eC = abs(sol.mean_V / V - 1), abs(sol.cost / C - 1)
            split = fm.resolution_errors(sol, rho_floor=RHO_FLOOR, rho_ceiling=RHO_CEILING)
            rows.append(dict(lam=lam, eps=eps, tol=tol, mean_V=sol.mean_V, cost=sol.cost,
                             error_estimate=sol.error_estimate, error_time=split.time,
                             error_space=split.space, Nt=sol.grid[0],
                             degree=sol.mesh.p, elements=sol.mesh.E,
                             rho_min=sol.rho_min, rho_max=sol.rho_max,
                             reference_mean_V=V, reference_cost=C, reference_n=n,
                             reference_rtol=rtol, reference_elements=2 * (dnodes.size - 1),
                             reference_change=ref_change, reference_cpu_s=cpu,
                             error_V=eV, error_cost=eC,
                             within_estimate=max(eV, eC) <= sol.error_estimate,
                             within_tol=max(eV, eC) <= tol))
            print(f"  tol {tol:g}: <V> {eV:.1e}, cost {eC:.1e} off, estimate "
                  f"{sol.error_estimate:.1e}, in time {split.time:.1e}, in space "
                  f"{split.space:.1e} ({sol.grid[0]} x {sol.mesh.p}, {sol.mesh.E} elements)",
                  flush=True)
    folder = ROOT / "data" if args.write_data else output_dir()
    folder.mkdir(parents=True, exist_ok=True)
    params = dict(gaits=[list(g) for g in GAITS], tols=list(TOLS),
                  reference_runs=[list(r) for r in REF_RUNS],
                  rho_floor=RHO_FLOOR, rho_ceiling=RHO_CEILING)
    for name, table in (("check_full_model_amplitude.csv", rows),
                        ("check_full_model_amplitude_reference.csv", ref_rows)):
        stamp(pd.DataFrame(table), folder / name, script=__file__, params=params)
        print(f"wrote {folder / name}")


if __name__ == "__main__":
    with threadpool_limits(1):
        main()
